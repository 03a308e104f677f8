//! The fitted model does not depend on how many threads fit it: the fitting pass's blocks
//! are fixed and their sums are taken in block order, whatever thread computed them.

use std::num::NonZeroUsize;

use crate::model_support::{Synth, dataset};
use fapstream::model::{FaceModel, FitConfig};

#[test]
fn thread_count_does_not_change_the_model() {
    // 4,500 coordinates: several blocks of the fitting pass (1,024 coordinates each) and of
    // the in-place passes over the 58,500-row coefficient matrices (2,048 rows each).
    let s = Synth {
        people: 4,
        expressions: 2,
        frames: 16,
        vertices: 1500,
        noise: 0.01,
    };
    let data = dataset(&s);
    let fit = |threads: usize| {
        let cfg = FitConfig {
            threads: NonZeroUsize::new(threads),
            ..FitConfig::default()
        };
        FaceModel::fit(&data, &cfg).expect("fit")
    };
    let one = fit(1);
    // More threads than this machine's cores too, so blocks finish in other orders.
    for threads in [2, 3, 8] {
        let m = fit(threads);
        assert_eq!(
            m.geometry_basis().d,
            one.geometry_basis().d,
            "{threads} threads"
        );
        assert_eq!(
            m.geometry_basis().styles,
            one.geometry_basis().styles,
            "{threads} threads"
        );
        for e in 0..s.expressions {
            let (a, b) = (m.motion_basis(e), one.motion_basis(e));
            assert_eq!(a.e, b.e, "{threads} threads, expression {e}");
            assert_eq!(a.styles, b.styles, "{threads} threads, expression {e}");
        }
    }
}
