//! The live view (`--view`, `src/view/`): its endpoints over real sockets (HTTP and the
//! WebSocket, with clients that read slowly or never, which must not change the links'
//! counters), `sim --view`, `trial --view` and `demo --view`, and the page itself in real headless
//! Chromium (SKIPPED when `/usr/bin/chromium` is absent) while a stream runs.

mod browser;
mod cdp;
#[path = "../cli_support/mod.rs"]
mod cli_support;
mod demo;
mod endpoints;
mod faces_and_devices;
mod support;
