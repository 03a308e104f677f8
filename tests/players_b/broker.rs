//! A real ActiveMQ broker for the tests: Debian's `activemq` package, started from the test
//! in a temporary directory with a STOMP connector on a free port (the package's own
//! instance has none), shared by the tests of this binary and killed when they end.
//!
//! `FAPSTREAM_STOMP_BROKER=HOST:PORT` uses a broker that is already running instead;
//! `FAPSTREAM_ACTIVEMQ_JAR` names another `activemq.jar`. Without Java or the jar, or when
//! the broker does not come up, [`broker`] returns why, and the tests say SKIPPED with it.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Where Debian's package puts the broker.
const DEBIAN_JAR: &str = "/usr/share/activemq/bin/activemq.jar";
/// How long a JVM on a loaded machine may take to open the connector.
const START_TIMEOUT: Duration = Duration::from_secs(120);

/// A running broker (its STOMP connector at `stomp`).
pub struct Broker {
    /// `127.0.0.1:PORT` of the STOMP connector.
    pub stomp: String,
    _child: Option<Child>,
    _dir: Option<tempfile::TempDir>,
}

/// The broker every test of this binary shares, or why there is none.
pub fn broker() -> Result<&'static Broker, String> {
    static BROKER: OnceLock<Result<Broker, String>> = OnceLock::new();
    BROKER.get_or_init(start).as_ref().map_err(Clone::clone)
}

/// The broker, or `None` after printing SKIPPED with the reason.
pub fn broker_or_skip(test: &str) -> Option<&'static Broker> {
    match broker() {
        Ok(b) => Some(b),
        Err(why) => {
            println!("SKIPPED {test}: no ActiveMQ broker: {why}");
            None
        }
    }
}

fn free_tcp_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free TCP port on 127.0.0.1")
        .port()
}

fn config(dir: &Path, port: u16) -> String {
    format!(
        r#"<beans xmlns="http://www.springframework.org/schema/beans"
  xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
  xsi:schemaLocation="http://www.springframework.org/schema/beans http://www.springframework.org/schema/beans/spring-beans.xsd
  http://activemq.apache.org/schema/core http://activemq.apache.org/schema/core/activemq-core.xsd">
  <broker xmlns="http://activemq.apache.org/schema/core" brokerName="fapstream-test"
          useJmx="false" persistent="false" advisorySupport="false"
          dataDirectory="{data}">
    <transportConnectors>
      <transportConnector name="stomp" uri="stomp://127.0.0.1:{port}"/>
    </transportConnectors>
  </broker>
</beans>
"#,
        data = dir.join("data").display()
    )
}

/// Whether a STOMP `CONNECT` to `addr` is answered with `CONNECTED`.
pub fn answers_stomp(addr: &str) -> bool {
    let Ok(mut s) = TcpStream::connect(addr) else {
        return false;
    };
    let _ = s.set_read_timeout(Some(Duration::from_secs(5)));
    if s.write_all(b"CONNECT\naccept-version:1.2\nhost:127.0.0.1\n\n\0")
        .is_err()
    {
        return false;
    }
    let mut buf = [0u8; 10];
    s.read_exact(&mut buf).is_ok() && buf.starts_with(b"CONNECTED")
}

fn start() -> Result<Broker, String> {
    if let Ok(addr) = std::env::var("FAPSTREAM_STOMP_BROKER") {
        return answers_stomp(&addr)
            .then(|| Broker {
                stomp: addr.clone(),
                _child: None,
                _dir: None,
            })
            .ok_or_else(|| format!("FAPSTREAM_STOMP_BROKER={addr} does not answer STOMP"));
    }
    let jar = std::env::var_os("FAPSTREAM_ACTIVEMQ_JAR")
        .map_or_else(|| PathBuf::from(DEBIAN_JAR), PathBuf::from);
    if !jar.exists() {
        return Err(format!(
            "{} not found (install Debian's activemq package)",
            jar.display()
        ));
    }
    let dir = tempfile::tempdir().map_err(|e| format!("a temporary directory: {e}"))?;
    let port = free_tcp_port();
    let xml = dir.path().join("activemq.xml");
    std::fs::write(&xml, config(dir.path(), port)).map_err(|e| e.to_string())?;
    let log = std::fs::File::create(dir.path().join("broker.log")).map_err(|e| e.to_string())?;
    let d = dir.path().display().to_string();
    // The JVM is started by a shell that kills it once this test process is gone (a static
    // is never dropped).
    let script = format!(
        "java -Xms32m -Xmx160m -XX:+UseSerialGC -XX:TieredStopAtLevel=1 \
         -Dactivemq.home=/usr/share/activemq -Dactivemq.base={d} -Dactivemq.conf={d} \
         -Dactivemq.data={d}/data -jar '{jar}' start 'xbean:file:{xml}' & J=$!; \
         while kill -0 {parent} 2>/dev/null && kill -0 $J 2>/dev/null; do sleep 1; done; \
         kill $J 2>/dev/null; wait $J",
        jar = jar.display(),
        xml = xml.display(),
        parent = std::process::id()
    );
    let mut child = Command::new("sh")
        .args(["-c", &script])
        .stdin(Stdio::null())
        .stdout(log.try_clone().map_err(|e| e.to_string())?)
        .stderr(log)
        .spawn()
        .map_err(|e| format!("starting java: {e}"))?;
    let stomp = format!("127.0.0.1:{port}");
    let begun = Instant::now();
    while begun.elapsed() < START_TIMEOUT {
        if let Ok(Some(status)) = child.try_wait() {
            let log = std::fs::read_to_string(dir.path().join("broker.log")).unwrap_or_default();
            return Err(format!(
                "the broker exited ({status}): {}",
                log.lines().rev().take(8).collect::<Vec<_>>().join(" | ")
            ));
        }
        if answers_stomp(&stomp) {
            eprintln!(
                "broker: ActiveMQ STOMP on {stomp} after {:.1} s",
                begun.elapsed().as_secs_f64()
            );
            return Ok(Broker {
                stomp,
                _child: Some(child),
                _dir: Some(dir),
            });
        }
        std::thread::sleep(Duration::from_millis(250));
    }
    let _ = child.kill();
    Err(format!(
        "no STOMP connector on {stomp} within {} s",
        START_TIMEOUT.as_secs()
    ))
}
