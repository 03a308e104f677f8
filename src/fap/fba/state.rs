//! The state the FBA encoder and decoder keep in step: the quantiser, the frame rate, the
//! mask and ranges of the last intra frame, the inter-frame tables and the last values.

use fapstream_protocol::{FAP_COUNT, FapMask};

use super::arith::FreqTable;
use super::default_m;

/// What both ends of an FBA stream know after each frame.
#[derive(Debug)]
pub(crate) struct CodecState {
    /// The global FAP quantiser.
    pub(crate) fq: u32,
    /// Frames per second (of the last intra frame, for a decoder).
    pub(crate) fps: f64,
    /// The mask of the last intra frame (`None` before the first).
    pub(crate) mask: Option<FapMask>,
    /// Intra ranges, units of 60 (index = FAP number - 1).
    pub(crate) m_i: [u8; FAP_COUNT],
    /// Inter ranges, units of 60.
    pub(crate) m_p: [u8; FAP_COUNT],
    /// Inter tables of the low-level FAPs (index = FAP number - 1) and of the 7 fields.
    pub(crate) p_tab: Vec<FreqTable>,
    pub(crate) ve_tab: Vec<FreqTable>,
    /// The last reconstructed low-level values, quantised units times their step.
    pub(crate) prev: [i64; FAP_COUNT],
    /// The last viseme and expression fields.
    pub(crate) prev_ve: [i64; 7],
}

impl CodecState {
    /// The state before the first frame: quantiser `fq`, `fps`, each FAP's default ranges.
    pub(crate) fn new(fq: u32, fps: f64) -> Self {
        let mut m_i = [0; FAP_COUNT];
        let mut m_p = [0; FAP_COUNT];
        for i in 2..FAP_COUNT {
            (m_i[i], m_p[i]) = default_m(i);
        }
        CodecState {
            fq,
            fps,
            mask: None,
            m_i,
            m_p,
            p_tab: Vec::new(),
            ve_tab: Vec::new(),
            prev: [0; FAP_COUNT],
            prev_ve: [0; 7],
        }
    }

    /// Fresh inter tables for an intra frame of `mask` at quantiser `fq`; intra tables are
    /// used once per intra frame.
    pub(crate) fn reset_tables(&mut self, mask: FapMask, fq: u32) {
        (self.p_tab, self.ve_tab) = super::inter_tables(mask, &self.m_p, fq);
    }
}
