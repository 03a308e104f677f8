//! What each destination of the stream got: checked against the frames sent (the UDP
//! device end and the recording exactly, the FBA relay within the codec's rounding, the
//! simulated head through its own figures, the servo boards through what they recorded),
//! one line each.

use fapstream_protocol::FapValues;

use super::stream::{RECORDING, Streamed};
use super::{DemoError, check, frame_values};
use crate::sim::link::LinkSpec;
use crate::sim::trial::Trace;

/// Checks every destination of `streamed` against `sent` and reports them: the clock,
/// the head, the UDP device end, the FBA relay, the recording, the servo boards (Unix),
/// then the caller's.
pub fn report(
    streamed: &Streamed,
    sent: &[FapValues],
    spec: &LinkSpec,
) -> Result<Vec<String>, DemoError> {
    let n = sent.len();
    let c = &streamed.status.clock;
    let mut lines = vec![format!(
        "stream: {} ticks at {} Hz, {} skipped; clock lateness p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
        c.ticks, c.rate_hz, c.skipped, c.lateness.p50_us, c.lateness.p99_us, c.lateness.max_us
    )];
    lines.push(head_line(streamed, spec, n)?);
    // The UDP device end: exactly the frames sent, in order, then neutral ones (the
    // session's shutdown sends the head to neutral).
    let udp = frame_values(&streamed.udp);
    check(udp.len() >= n, || {
        format!(
            "UDP: the receiver decoded {} frames of the {n} sent",
            udp.len()
        )
    })?;
    if let Some(i) = (0..n).find(|&i| udp[i] != sent[i]) {
        return Err(DemoError::Check(format!(
            "UDP: frame {i} decoded as {:?}, sent as {:?}",
            udp[i], sent[i]
        )));
    }
    check(
        udp[n..].iter().all(|v| v.values.iter().all(|&x| x == 0)),
        || "UDP: a frame after the stream was not neutral".into(),
    )?;
    lines.push(format!(
        "  UDP device end (udp://127.0.0.1): {n} frames decoded equal by the receiver, then {} neutral at shutdown",
        udp.len() - n
    ));
    // The player relay: the FBA codec rounds to its quantiser's steps.
    let fba = &streamed.fba;
    check(fba.frames.len() >= n, || {
        format!(
            "FBA relay: the decoder got {} frames of the {n} sent",
            fba.frames.len()
        )
    })?;
    let worst = largest_difference(&fba.frames, sent);
    let at = worst.at.map_or(String::new(), |(i, k)| {
        format!(" on FAP {k}, step {}, frame {i}", worst.step)
    });
    check(2 * worst.fapu <= i32::from(worst.step), || {
        format!(
            "FBA relay: {} FAPU between a value decoded and the value sent{at}: more than half its quantiser step",
            worst.fapu
        )
    })?;
    lines.push(format!(
        "  player relay (fba+udp, the visage FBA bitstream): {} frames decoded by an in-process FBA decoder from {} datagrams, every FAP within half its quantiser step of the value sent (the worst {:.2} step: {} FAPU{at})",
        fba.frames.len(),
        fba.datagrams,
        f64::from(worst.fapu) / f64::from(worst.step.max(1)),
        worst.fapu
    ));
    let (path, recorded) = &streamed.recording;
    check(recorded.len() >= n, || {
        format!(
            "{RECORDING}: {} frames read back of the {n} sent",
            recorded.len()
        )
    })?;
    if let Some(i) = (0..n).find(|&i| recorded[i] != sent[i]) {
        return Err(DemoError::Check(format!(
            "{RECORDING}: frame {i} read back as {:?}, sent as {:?}",
            recorded[i], sent[i]
        )));
    }
    lines.push(format!(
        "  recording {}: {} frames read back equal ({n} of the programme, {} neutral at the end)",
        path.display(),
        recorded.len(),
        recorded.len() - n
    ));
    #[cfg(unix)]
    lines.extend(super::boards::report(&streamed.boards, &streamed.status)?);
    lines.extend(extra_lines(streamed));
    Ok(lines)
}

/// The worst FAP the FBA codec returned, relative to its quantiser step.
struct Worst {
    /// Its difference from the value sent, FAPU.
    fapu: i32,
    /// Its quantiser step at `fap_quant` = 1 (the demo's relay), FAPU.
    step: u16,
    /// The frame and FAP.
    at: Option<(usize, usize)>,
}

/// The FAP (3..=68) of `got` furthest from `sent`'s in quantiser steps.
fn largest_difference(got: &[FapValues], sent: &[FapValues]) -> Worst {
    let mut worst = Worst {
        fapu: 0,
        step: 1,
        at: None,
    };
    for (i, (g, w)) in got.iter().zip(sent).enumerate() {
        for k in w.mask.iter().filter(|&k| k >= 3) {
            let fapu = (g.get(k).unwrap_or(0) - w.get(k).unwrap_or(0)).abs();
            let step = crate::fap::fap(k).map_or(1, |f| f.quant_step.max(1));
            // fapu / step > worst.fapu / worst.step, without dividing.
            if i64::from(fapu) * i64::from(worst.step) > i64::from(worst.fapu) * i64::from(step) {
                worst = Worst {
                    fapu,
                    step,
                    at: Some((i, k)),
                };
            }
        }
    }
    worst
}

/// The simulated head's line, checking that it applied frames.
fn head_line(streamed: &Streamed, spec: &LinkSpec, n: usize) -> Result<String, DemoError> {
    let h = &streamed.head;
    check(h.frames_applied > 0, || {
        format!("the simulated head applied none of the {n} frames sent")
    })?;
    let link = &h.link_to_head.fap_frames;
    let sink = streamed
        .status
        .sinks
        .first()
        .map_or(0, |k| k.sent + k.drops());
    let (moved, still) = moved_channels(&streamed.trace);
    let still_text = if still.is_empty() {
        String::new()
    } else {
        format!("; never moved: {}", still.join(", "))
    };
    Ok(format!(
        "  simulated head {} (loopback simulator, link {spec}): {sink} frames sent, {} reached the head, {} applied, {} lost and {} damaged on the link, {} dropped at the sender; latency p50 {:.1} ms, p99 {:.1} ms; {moved} of {} channels moved{still_text}",
        h.profile,
        h.frames_in,
        h.frames_applied,
        link.lost,
        link.damaged,
        link.dropped_at_sender,
        h.latency_ms.p50,
        h.latency_ms.p99,
        streamed.trace.names.len(),
    ))
}

/// How many channels of `trace` were commanded away from neutral (by more than 2 device
/// units), and the names of those that never were.
pub fn moved_channels(trace: &Trace) -> (usize, Vec<String>) {
    let mut still = Vec::new();
    for (i, name) in trace.names.iter().enumerate() {
        let neutral = trace.ranges.get(i).map_or(0.0, |r| r.1);
        let moved =
            (trace.commanded.get(i)).is_some_and(|c| c.iter().any(|&p| (p - neutral).abs() > 2.0));
        if !moved {
            still.push(name.clone());
        }
    }
    (trace.names.len() - still.len(), still)
}

/// One line for each destination the caller added (`--to`, the view).
fn extra_lines(streamed: &Streamed) -> Vec<String> {
    (streamed.status.sinks.iter())
        .filter(|k| !streamed.own.contains(&k.address))
        .map(|k| {
            let state = k
                .device_state
                .as_ref()
                .map_or(String::new(), |s| format!("; {s}"));
            format!(
                "  {}: {} frames sent, {} bytes, {} dropped{state}",
                k.address,
                k.sent,
                k.bytes,
                k.drops()
            )
        })
        .collect()
}
