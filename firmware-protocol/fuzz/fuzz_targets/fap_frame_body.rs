//! Any bytes as a FapFrame body: the zero-copy view and the value decoder never panic and
//! agree with each other.
#![no_main]

use fapstream_protocol::message::{FapFrame, FapFrameView};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let view = FapFrameView::parse(data);
    let repr = FapFrame::decode_body(data, false);
    assert_eq!(view.is_ok(), repr.is_ok());
    if let (Ok(v), Ok(f)) = (view, repr) {
        assert_eq!(v.mask(), f.values.mask);
        for (fap, value) in v.values() {
            assert_eq!(f.values.get(fap), Some(value));
        }
    }
});
