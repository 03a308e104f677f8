//! Default expressions of each model: which shapes mix, with what weight, in which order
//! (later parts lag), and which are optional (present for some people only).
//!
//! Part names: `{S}` expands to the `_L`/`_R` pair, `{s}` to the `l`/`r` pair of a FAP
//! unit; a plain name is a shape or the two halves of a split shape. CANDIDE FAP-unit
//! weights are FAP values (in FAPU); every other weight is a blend weight.

/// A recipe table: expression name -> (part, weight, optional).
pub(crate) type Table = &'static [(&'static str, &'static [(&'static str, f64, bool)])];

/// Surrey Face Model: its six blendshapes, each with a little of a related one for some
/// people.
pub(crate) const SFM: Table = &[
    (
        "happiness",
        &[("happiness", 1.0, false), ("surprise", 0.12, true)],
    ),
    ("surprise", &[("surprise", 1.0, false), ("fear", 0.2, true)]),
    ("anger", &[("anger", 1.0, false), ("disgust", 0.25, true)]),
    ("sadness", &[("sadness", 1.0, false), ("fear", 0.15, true)]),
    ("disgust", &[("disgust", 1.0, false), ("anger", 0.2, true)]),
    ("fear", &[("fear", 1.0, false), ("surprise", 0.25, true)]),
];

/// ICT-FaceKit: prototypical expressions from its FACS-related ARKit shapes.
pub(crate) const ICT: Table = &[
    (
        "smile",
        &[
            ("mouthSmile_{S}", 1.0, false),
            ("cheekSquint_{S}", 0.6, false),
            ("eyeSquint_{S}", 0.3, true),
            ("mouthDimple_{S}", 0.25, true),
            ("jawOpen", 0.12, true),
        ],
    ),
    (
        "surprise",
        &[
            ("browInnerUp_{S}", 1.0, false),
            ("browOuterUp_{S}", 0.9, false),
            ("eyeWide_{S}", 0.8, false),
            ("jawOpen", 0.45, false),
            ("mouthFunnel", 0.15, true),
        ],
    ),
    (
        "anger",
        &[
            ("browDown_{S}", 1.0, false),
            ("eyeSquint_{S}", 0.6, false),
            ("noseSneer_{S}", 0.4, false),
            ("mouthPress_{S}", 0.5, false),
            ("mouthFrown_{S}", 0.3, true),
            ("jawForward", 0.15, true),
        ],
    ),
    (
        "sadness",
        &[
            ("browInnerUp_{S}", 0.9, false),
            ("mouthFrown_{S}", 0.8, false),
            ("mouthShrugLower", 0.4, false),
            ("eyeSquint_{S}", 0.2, true),
            ("eyeLookDown_{S}", 0.3, true),
        ],
    ),
    (
        "disgust",
        &[
            ("noseSneer_{S}", 1.0, false),
            ("mouthUpperUp_{S}", 0.7, false),
            ("browDown_{S}", 0.4, false),
            ("mouthShrugUpper", 0.3, true),
            ("cheekSquint_{S}", 0.4, true),
        ],
    ),
    (
        "fear",
        &[
            ("browInnerUp_{S}", 1.0, false),
            ("eyeWide_{S}", 1.0, false),
            ("browOuterUp_{S}", 0.4, false),
            ("mouthStretch_{S}", 0.7, false),
            ("jawOpen", 0.2, true),
        ],
    ),
];

/// CANDIDE-3: action units (blend weights) and FAP units (values in FAPU).
pub(crate) const CANDIDE: Table = &[
    (
        "smile",
        &[
            ("raise_{s}_cornerlip_o", 250.0, false),
            ("stretch_{s}_cornerlip_o", 110.0, false),
            ("raise_{s}_cornerlip", 230.0, false),
            ("stretch_{s}_cornerlip", 100.0, false),
            ("lift_{s}_cheek", 80.0, true),
            ("upper_lip_raiser", 0.2, true),
        ],
    ),
    (
        "surprise",
        &[
            ("outer_brow_raiser", 0.5, false),
            ("raise_{s}_i_eyebrow", 200.0, false),
            ("upper_lid_raiser", 0.6, false),
            ("jaw_drop", 0.5, false),
        ],
    ),
    (
        "anger",
        &[
            ("brow_lowerer", 0.7, false),
            ("lid_tightener", 0.6, false),
            ("lip_presser", 0.6, false),
            ("squeeze_{s}_eyebrow", 100.0, true),
            ("nose_wrinkler", 0.4, true),
        ],
    ),
    (
        "sadness",
        &[
            ("raise_{s}_i_eyebrow", 150.0, false),
            ("lip_corner_depressor", 0.6, false),
            ("squeeze_{s}_eyebrow", 60.0, false),
            ("raise_{s}_o_eyebrow", -60.0, true),
            ("eyes_closed", 0.15, true),
        ],
    ),
    (
        "disgust",
        &[
            ("nose_wrinkler", 0.8, false),
            ("upper_lip_raiser", 0.7, false),
            ("brow_lowerer", 0.3, false),
            ("lip_corner_depressor", 0.3, true),
        ],
    ),
    (
        "fear",
        &[
            ("outer_brow_raiser", 0.4, false),
            ("raise_{s}_i_eyebrow", 200.0, false),
            ("upper_lid_raiser", 0.8, false),
            ("lip_stretcher", 0.6, false),
            ("jaw_drop", 0.2, true),
        ],
    ),
];
