use fapstream::face::builtin::{BuiltinOptions, try_dataset};
use fapstream::fap::deform::{DeformOptions, FapDeformer};
use fapstream::fap::extract::{ExtractOptions, FapExtractor, eyeball_centres};
#[test]
fn scan() {
    let data = try_dataset(&BuiltinOptions { people: 1, frames: 12, noise_mm: 0.0, ..Default::default() }).unwrap();
    for seq in &data.sequences {
        let neutral = seq.frames.neutral();
        let ex = FapExtractor::new(neutral, &data.features, ExtractOptions { eye_centres: eyeball_centres(neutral, &data.features, &data.topology), ..Default::default() }).unwrap();
        let de = FapDeformer::new(neutral, &data.features, Some(&data.topology), DeformOptions::default()).unwrap();
        let f = seq.frames.frame(6);
        let v = ex.extract(f).unwrap();
        let g = de.deform(&v);
        let n = neutral.len()/3;
        // error binned by region: y bands
        let mut bins = std::collections::BTreeMap::new();
        for u in 0..n {
            let e: [f64;3] = std::array::from_fn(|k| f[3*u+k]-g[3*u+k]);
            let m: [f64;3] = std::array::from_fn(|k| f[3*u+k]-neutral[3*u+k]);
            let key = ((neutral[3*u+1]/20.0).floor() as i32, if neutral[3*u+2] > 0.0 {1} else {0});
            let b = bins.entry(key).or_insert(([0.0f64;3],[0.0f64;3],0usize));
            for k in 0..3 { b.0[k] += e[k]*e[k]; b.1[k] += m[k]*m[k]; }
            b.2 += 1;
        }
        eprintln!("== {} faps: {:?}", seq.expression, v.mask.iter().filter_map(|i| v.get(i).map(|x| (i,x))).filter(|x| x.1 != 0).collect::<Vec<_>>());
        for (k, (e, m, c)) in bins { let c = c as f64; eprintln!("y {:4} front {} n {:4}: err xyz {:.2} {:.2} {:.2}  motion {:.2} {:.2} {:.2}", k.0*20, k.1, c, (e[0]/c).sqrt(), (e[1]/c).sqrt(), (e[2]/c).sqrt(), (m[0]/c).sqrt(), (m[1]/c).sqrt(), (m[2]/c).sqrt()); }
    }
}
