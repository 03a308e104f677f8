//! How each command of the docs is run: one entry per distinct command, keyed by its text as
//! the page writes it (continuation lines joined, the comment dropped).
//!
//! The substitution table (applied to every command that runs here):
//!
//! | in the docs | here |
//! |---|---|
//! | `127.0.0.1:PORT`, `0.0.0.0:PORT` | a free port, the same for every command of one run (so `stream --to udp://127.0.0.1:9000` reaches `sim --listen udp://127.0.0.1:9000`) |
//! | `/dev/ttyACM0` ([`Plan::SerialHead`]) | a pseudo-terminal whose far end `fapstream sim --listen serial://PTY` serves, joined by a null modem in the test |
//! | `/dev/pts/3` ([`Plan::ListenPty`]) | a fresh pseudo-terminal |
//! | a device that cannot exist here (`/dev/ttyACM0` of a relay, `can0`, `vcan0`, `/dev/ttyUSB0`, `/dev/i2c-1`: [`Plan::Refused`]) | the run must be refused at once with the message the docs give for a missing device (skipped, saying so, where the device does exist: the test never drives real hardware) |
//! | a Greta broker, a Maestro, a Dynamixel bus, Xface/VREng/FBA players, a Zenoh bus ([`Plan::Covered`]) | the named test, which runs that command against a real ActiveMQ, an emulated board on a pty, stand-ins of the players or real Zenoh sessions; this test checks that it still exists |
//! | a command that runs until stopped ([`Plan::Serves`], [`Plan::View`]) | started, checked (its ready line; the page served), then stopped with SIGINT |

/// How one command is run.
#[derive(Debug)]
pub enum Plan {
    /// Runs to success within this many seconds.
    Ok(u64),
    /// Needs espeak-ng: runs to success when it is installed, else SKIPPED saying so.
    Espeak,
    /// A device that cannot exist here: the run fails at once and its stderr holds the text.
    /// The path is checked first; where it exists the command is skipped (no real hardware).
    Refused {
        /// The device's path (`/dev/...`, `/sys/class/net/...`).
        device: &'static str,
        /// What the error must say.
        says: &'static str,
    },
    /// Runs until stopped: prints this on stderr, then stops cleanly on SIGINT.
    Serves(&'static str),
    /// `sim --listen serial:///dev/pts/3`: on a fresh pseudo-terminal, as [`Plan::Serves`].
    ListenPty,
    /// Runs to success against the docs command `peer` started first (it prints `ready`).
    Peer {
        /// The peer's command, as a page writes it.
        peer: &'static str,
        /// What the peer prints on stderr once it is ready.
        ready: &'static str,
    },
    /// `/dev/ttyACM0` is a pseudo-terminal served by `fapstream sim --listen serial://`.
    SerialHead,
    /// A `control` command, to a `stream --control` on a simulated head the test runs.
    Control,
    /// A `--view` stream: its page is fetched while it runs, then it is stopped.
    View,
    /// Run by another test against the real thing (or its stand-in): that test's file and the
    /// functions in it that run this command.
    Covered(&'static str, &'static [&'static str]),
    /// A cargo command: its target exists (a test, bench or example), or it is `.ci/run`'s.
    Cargo,
}

/// Files a command needs in the scratch directory before it runs.
#[derive(Debug)]
pub enum Setup {
    /// A signing key file for the simulated head3 (`fapstream keygen --device`, head3's
    /// unique id: without it the signed session does not start, see docs/link.md).
    Key(&'static str),
    /// No file of this name (a command that refuses to overwrite one).
    Absent(&'static str),
    /// A one-second `.fap` recording, made by `fapstream fap extract`.
    Recording(&'static str),
    /// A short MBROLA `.pho` file saying "hello".
    Pho(&'static str),
    /// Rhubarb Lip Sync cues (TSV) for the same second.
    Cues(&'static str),
    /// One second of quiet 16-bit mono WAV at 22,050 Hz.
    Wav(&'static str),
}

/// One command of the docs and how it is run.
#[derive(Debug)]
pub struct Entry {
    /// The command as the page writes it.
    pub cmd: &'static str,
    /// How it is run.
    pub plan: Plan,
    /// What it needs first.
    pub setup: &'static [Setup],
}

const fn e(cmd: &'static str, plan: Plan) -> Entry {
    Entry {
        cmd,
        plan,
        setup: &[],
    }
}

const fn with(cmd: &'static str, plan: Plan, setup: &'static [Setup]) -> Entry {
    Entry { cmd, plan, setup }
}

const SIM_UDP_9000: Plan = Plan::Peer {
    peer: "fapstream sim --listen udp://127.0.0.1:9000",
    ready: "listening on",
};
const NO_TTY_ACM0: Plan = Plan::Refused {
    device: "/dev/ttyACM0",
    says: "serial port /dev/ttyACM0 does not exist",
};
const ZENOH: &str = "tests/zenoh/processes.rs";

/// Every command of README.md and docs/*.md.
pub const PLANS: &[Entry] = &[
    // README.md
    e("cargo run --release -- demo", Plan::Cargo),
    e(
        "cargo test --workspace --features fapstream/audio,fapstream/zenoh",
        Plan::Cargo,
    ),
    e(
        "fapstream dataset builtin --people 4 --frames 40 --seed 0 --out mydata",
        Plan::Ok(120),
    ),
    e(
        "fapstream train --data mydata --out face.model",
        Plan::Ok(120),
    ),
    e(
        "fapstream synth --model face.model --expression smile --geometry p0=0.5,p1=0.5 --motion p2=1 --gamma 1.3 --tau 1.25 --frames 40 --out smile-synth",
        Plan::Ok(120),
    ),
    e(
        "fapstream fap extract --model face.model --expression smile --seconds 2 --out smile.fap",
        Plan::Ok(120),
    ),
    e(
        "fapstream stream --model face.model --to 'serial:///dev/ttyACM0?baud=115200' --play smile --duration 5s",
        Plan::SerialHead,
    ),
    e(
        "fapstream stream --to 'maestro:///dev/ttyACM0?profile=examples/heads/head12-maestro.toml' --play smile --duration 5s",
        Plan::Covered(
            "tests/servo_maestro/main.rs",
            &["fn stream_moves_the_maestro_along_the_smile_and_ends_at_neutral"],
        ),
    ),
    e(
        "fapstream stream --to greta+stomp://127.0.0.1:61613 --play smile --duration 5s",
        Plan::Covered(
            "tests/players_b/relay.rs",
            &["fn stream_publishes_what_greta_s_receiver_reads"],
        ),
    ),
    e(
        "fapstream relay --from greta+stomp://127.0.0.1:61613 --to 'loopback?profile=examples/heads/head12.toml'",
        Plan::Covered(
            "tests/players_b/relay.rs",
            &["fn relay_moves_frames_greta_publishes_to_a_udp_head"],
        ),
    ),
    e(
        "fapstream say \"Hello, I am a talking head\" --expression smile --to 'loopback?profile=examples/heads/head12.toml' --json",
        Plan::Espeak,
    ),
    e(
        "fapstream trial --profile examples/heads/head12.toml --link \"baud=115200,loss=0.2,ber=1e-4,reorder=0.05,drop_at=5s,restore_at=7s\" --duration 10s --json --plot trial.png",
        Plan::Ok(180),
    ),
    e(
        "fapstream stream --to 'loopback?profile=examples/heads/head3.toml' --play smile --duration 30s --view 127.0.0.1:8080",
        Plan::View,
    ),
    // docs/data-format.md
    e(
        "fapstream render --builtin --person p0 --view both --out face-p0-expressions.png",
        Plan::Ok(120),
    ),
    e(
        "fapstream render --builtin --out face-people.png",
        Plan::Ok(120),
    ),
    e(
        "fapstream render --builtin --person p3 --expression smile --every 5 --view both --out face-p3-smile.png",
        Plan::Ok(120),
    ),
    // docs/firmware.md
    e(
        "cargo test -p fapstream-protocol --test vectors",
        Plan::Cargo,
    ),
    // docs/hardware.md
    e("fapstream ports", Plan::Ok(30)),
    e(
        "fapstream stream --to 'loopback?profile=examples/heads/head12-maestro.toml' --play smile --duration 5s --json",
        Plan::Ok(60),
    ),
    e(
        "fapstream stream --to 'maestro:///dev/ttyACM0?profile=examples/heads/head12-maestro.toml' --play smile --duration 5s --control 127.0.0.1:7878",
        Plan::Covered(
            "tests/servo_maestro/safety.rs",
            &["fn estop_freezes_every_channel_and_latches_then_neutral_ramps_home"],
        ),
    ),
    e(
        "fapstream control estop --control 127.0.0.1:7878",
        Plan::Control,
    ),
    // docs/link.md
    with(
        "fapstream keygen lab-head.key --key-id 1 --device 8b29214672c2b590",
        Plan::Ok(30),
        &[Setup::Absent("lab-head.key")],
    ),
    e(
        "fapstream sim --listen udp://127.0.0.1:47268 --keyfile lab-head.key",
        Plan::Serves("signing required"),
    ),
    // The keyed `sim --listen` above heard no host but left its floor file; the next head
    // loads it, and the host, addressing it, is taken (docs/link.md).
    with(
        "fapstream stream --play smile --duration 3s --to 'udp://127.0.0.1:47268?keyfile=lab-head.key&head=3'",
        Plan::Peer {
            peer: "fapstream sim --listen udp://127.0.0.1:47268 --keyfile lab-head.key",
            ready: "listening on",
        },
        &[],
    ),
    e("cargo test --test link", Plan::Cargo),
    e(
        "FAPSTREAM_REQUIRE_VCAN=1 cargo test --test link vcan",
        Plan::Cargo,
    ),
    e("cargo bench --bench link", Plan::Cargo),
    // docs/overview.md
    e(
        "fapstream stream --to udp://127.0.0.1:9000 --fps 100 --duration 5s --play smile --one-way",
        Plan::Ok(60),
    ),
    e(
        "fapstream stream --to serial:///dev/ttyACM0?baud=115200 --to can://can0?fd=1 --control 127.0.0.1:7878",
        Plan::Refused {
            device: "/dev/ttyACM0",
            says: "does not exist",
        },
    ),
    with(
        "fapstream play recording.fap --to udp://127.0.0.1:9000",
        SIM_UDP_9000,
        &[Setup::Recording("recording.fap")],
    ),
    e(
        "fapstream relay --from udp://127.0.0.1:9001 --to serial:///dev/ttyACM0",
        NO_TTY_ACM0,
    ),
    e(
        "fapstream stream --to 'loopback?profile=examples/heads/head12.toml' --play smile --duration 5s --json",
        Plan::Ok(60),
    ),
    with(
        "fapstream keygen lab-head.key",
        Plan::Ok(30),
        &[Setup::Absent("lab-head.key")],
    ),
    e(
        "fapstream sim --listen udp://127.0.0.1:9000",
        Plan::Serves("listening on"),
    ),
    e("cargo run --release --example train_and_synth", Plan::Cargo),
    e("cargo run --release --example stream_udp", Plan::Cargo),
    e("cargo run --release --example custom_sink", Plan::Cargo),
    e("cargo run --release --example hil_trial", Plan::Cargo),
    e("cargo run --release --example greta_relay", Plan::Cargo),
    e("cargo run --release --example talking_head", Plan::Cargo),
    e("cargo run --release --example stream_smile", Plan::Cargo),
    // docs/players.md
    e(
        "fapstream stream --to greta+stomp://127.0.0.1:61613 --play smile --duration 10s",
        Plan::Covered(
            "tests/players_b/relay.rs",
            &["fn stream_publishes_what_greta_s_receiver_reads"],
        ),
    ),
    e(
        "fapstream relay --from greta+stomp://127.0.0.1:61613 --to serial:///dev/ttyACM0",
        Plan::Covered(
            "tests/players_b/relay.rs",
            &["fn relay_moves_frames_greta_publishes_to_a_udp_head"],
        ),
    ),
    e(
        "fapstream stream --to xface://127.0.0.1:50011 --to vaps://0.0.0.0:4150 --to fba+tcp://0.0.0.0:5005 --fps 25 --play smile --duration 10s",
        Plan::Covered(
            "tests/players_a/all.rs",
            &["fn one_stream_feeds_xface_vreng_greta_and_an_fba_player_at_once"],
        ),
    ),
    e(
        "fapstream relay --from vaps://127.0.0.1:4150 --to udp://127.0.0.1:9001",
        Plan::Covered("tests/players_a/relay.rs", &["fn relay_from_a_vaps_server"]),
    ),
    // docs/servos.md
    e(
        "fapstream stream --to 'dynamixel:///dev/ttyUSB0?baud=1000000&profile=examples/heads/head12-dynamixel.toml' --play smile --duration 5s",
        Plan::Covered(
            "tests/servo_dynamixel/stream.rs",
            &["fn the_smile_moves_the_servos_within_their_limits_then_neutral_then_torque_off"],
        ),
    ),
    e(
        "fapstream stream --to 'pca9685:///dev/i2c-1?address=0x40&profile=examples/heads/head12-pca9685.toml' --play smile --duration 5s",
        Plan::Refused {
            device: "/dev/i2c-1",
            says: "opening the I2C bus: No such file or directory",
        },
    ),
    // docs/sim.md
    e(
        "fapstream trial --profile examples/heads/head12.toml --link \"baud=115200,loss=0.2,ber=1e-4,reorder=0.05,drop_at=5s,restore_at=7s\" --duration 10s --play smile --play surprise --json --plot trial.png",
        Plan::Ok(180),
    ),
    e(
        "fapstream sim --listen serial:///dev/pts/3?baud=115200",
        Plan::ListenPty,
    ),
    e(
        "fapstream sim --listen can://vcan0",
        Plan::Refused {
            device: "/sys/class/net/vcan0",
            says: "CAN interface vcan0 does not exist",
        },
    ),
    with(
        "fapstream sim --listen udp://127.0.0.1:9000 --keyfile head.key",
        Plan::Serves("signing required"),
        &[Setup::Key("head.key")],
    ),
    e(
        "fapstream sim --listen udp://127.0.0.1:9000 --keyfile head.key --json",
        Plan::Serves("signing required"),
    ),
    with(
        "fapstream stream --to \"udp://127.0.0.1:9000?keyfile=head.key&head=3\" --play smile --duration 3s",
        Plan::Peer {
            peer: "fapstream sim --listen udp://127.0.0.1:9000 --keyfile head.key --json",
            ready: "listening on",
        },
        &[],
    ),
    // docs/speech.md
    e(
        "fapstream say \"Hello, I am a talking head\" --expression smile --to 'file://talk.fap?profile=xface'",
        Plan::Espeak,
    ),
    with(
        "fapstream say --pho hello.pho --audio hello.wav --to udp://127.0.0.1:9000",
        SIM_UDP_9000,
        &[Setup::Pho("hello.pho"), Setup::Wav("hello.wav")],
    ),
    with(
        "fapstream say --cues hello.tsv --audio hello.wav --to 'loopback?profile=examples/heads/head3.toml'",
        Plan::Ok(60),
        &[Setup::Cues("hello.tsv"), Setup::Wav("hello.wav")],
    ),
    e(
        "fapstream say \"Hi\" --control 127.0.0.1:7878 --to 'loopback?profile=examples/heads/head3.toml'",
        Plan::Covered("tests/speech/control.rs", &["\"--control\""]),
    ),
    // docs/view.md
    e(
        "fapstream stream --to 'loopback?profile=examples/heads/head3.toml' --play smile --view 127.0.0.1:8080",
        Plan::View,
    ),
    // docs/zenoh.md: tests/zenoh runs each against real Zenoh sessions (feature `zenoh`).
    e(
        "fapstream sim --listen 'zenoh://fapstream/head1/frames?listen=tcp/127.0.0.1:7447'",
        Plan::Covered(
            ZENOH,
            &["fn a_stream_drives_a_simulated_head_in_another_process_peer_to_peer"],
        ),
    ),
    e(
        "fapstream stream --to 'zenoh://fapstream/head1/frames?connect=tcp/127.0.0.1:7447' --control-zenoh 'zenoh://fapstream/head1/frames?connect=tcp/127.0.0.1:7447' --play smile",
        Plan::Covered(
            ZENOH,
            &["fn control_commands_are_answered_as_zenoh_queries"],
        ),
    ),
    e(
        "fapstream control status --control 'zenoh://fapstream/head1/frames?connect=tcp/127.0.0.1:7447'",
        Plan::Covered(
            ZENOH,
            &["fn control_commands_are_answered_as_zenoh_queries"],
        ),
    ),
    e(
        "fapstream relay --from 'zenoh://fapstream/head3/frames?listen=tcp/0.0.0.0:7447&head=3' --to serial:///dev/ttyACM0",
        Plan::Covered(
            ZENOH,
            &["fn a_gateway_relays_the_bus_to_a_head_on_a_pseudo_terminal"],
        ),
    ),
    e(
        "fapstream relay --from 'zenoh://fapstream/head3/frames?connect=tcp/10.0.0.5:7447' --to file://take1.fap",
        Plan::Covered(
            "tests/zenoh/signed.rs",
            &["fn a_keyed_recorder_writes_every_verified_frame_off_the_bus"],
        ),
    ),
    e(
        "fapstream zenoh-router --listen tcp/0.0.0.0:7447",
        Plan::Covered(
            "tests/zenoh/router.rs",
            &["fn a_router_restart_is_survived"],
        ),
    ),
    e(
        "fapstream stream --to 'zenoh://fapstream/*/frames?connect=tcp/10.0.0.5:7447' --one-way",
        Plan::Covered(
            ZENOH,
            &["fn several_heads_share_one_session_and_a_wildcard_drives_them_all"],
        ),
    ),
    e(
        "fapstream sim --listen 'zenoh://fapstream/head1/frames?config=examples/zenoh/head-usrpwd.json5&listen=tcp/0.0.0.0:7447'",
        Plan::Covered(
            ZENOH,
            &["fn a_head_with_a_password_dictionary_takes_only_hosts_that_give_the_password"],
        ),
    ),
    e(
        "fapstream stream --to 'zenoh://lab:change-me@fapstream/head1/frames?connect=tcp/HEAD:7447'",
        Plan::Covered(
            ZENOH,
            &["fn a_head_with_a_password_dictionary_takes_only_hosts_that_give_the_password"],
        ),
    ),
];

/// The entry of `cmd`, if it has one.
pub fn find(cmd: &str) -> Option<&'static Entry> {
    PLANS.iter().find(|p| p.cmd == cmd)
}
