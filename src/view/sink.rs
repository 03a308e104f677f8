//! The view's sink: takes the pipeline's frames and leaves the newest in the [`ViewHub`]
//! (`view://HOST:PORT`, made only by [`super::ViewServer::factory`]: the address names the
//! server it feeds).

use std::sync::Arc;

use super::SCHEME;
use super::hub::ViewHub;
use crate::sink::{
    Address, OutFrame, Sink, SinkBase, SinkError, SinkFactory, SinkIo, StatsRecorder, StreamInfo,
};

/// Feeds one [`ViewHub`].
pub(crate) struct ViewSink {
    address: String,
    hub: Arc<ViewHub>,
    stats: Option<StatsRecorder>,
}

impl SinkIo for ViewSink {
    type Event = ();

    fn address(&self) -> &str {
        &self.address
    }

    async fn open(&mut self, stream: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        if let Ok(mut r) = self.hub.rate_hz.lock() {
            *r = stream.rate_hz;
        }
        stats.set_connected(true);
        self.stats = Some(stats.clone());
        Ok(())
    }

    async fn frame(&mut self, frame: &OutFrame) {
        self.hub.offer(frame.values, frame.tick);
        if let Some(s) = &self.stats {
            s.frame_sent(frame.key_frame);
        }
    }

    async fn finish(&mut self) {
        if let Some(s) = &self.stats {
            s.set_connected(false);
        }
    }
}

/// Makes the sink of one view server.
pub(crate) struct ViewSinkFactory {
    pub(crate) hub: Arc<ViewHub>,
}

impl SinkFactory for ViewSinkFactory {
    fn scheme(&self) -> &'static str {
        SCHEME
    }

    fn usage(&self) -> &'static str {
        "view://HOST:PORT (given by --view HOST:PORT: the browser view's server)"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        address.expect_no_credentials()?;
        address.expect_keys(&[])?;
        Ok(SinkBase::boxed(ViewSink {
            address: address.as_str().to_string(),
            hub: self.hub.clone(),
            stats: None,
        }))
    }
}
