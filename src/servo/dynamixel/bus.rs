//! The driver's side of the bus: `dynamixel2`'s packet layer (header, byte stuffing, CRC-16,
//! status parsing) with every wait bounded by a deadline the driver computes from the baud
//! rate, the servos' return delay and a slack, so a silent servo costs a few milliseconds of
//! one tick, not the crate's default 34 ms per answer.

use std::path::Path;
use std::time::{Duration, Instant};

use dynamixel2::instructions::{SyncWriteData, instruction_id, packet_id};
use dynamixel2::{Bus, ReadError};

use super::table::{instruction_bytes, status_bytes};

/// A status packet, copied out of the bus's buffer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Status {
    /// The servo that sent it.
    pub id: u8,
    /// The error byte (bit 7: alert, a hardware error; the rest: the instruction's error).
    pub error: u8,
    /// The parameters.
    pub params: Vec<u8>,
}

impl Status {
    /// Whether the alert bit (a hardware error) is set.
    pub fn alert(&self) -> bool {
        self.error & 0x80 != 0
    }
}

/// Why a transfer failed.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// Writing the instruction failed.
    #[error("writing: {0}")]
    Write(#[from] dynamixel2::WriteError),
    /// No status arrived in time.
    #[error("no answer within {0:?}")]
    Silent(Duration),
    /// The status was wrong (checksum, id, length) or reported an instruction error.
    #[error("{0}")]
    Read(ReadError),
    /// The status answered for another servo.
    #[error("the answer came from id {0}")]
    WrongId(u8),
    /// The status carried the wrong number of parameter bytes.
    #[error("{got} parameter bytes in the answer, expected {expected}")]
    Length {
        /// What came.
        got: usize,
        /// What the instruction asks for.
        expected: usize,
    },
}

/// A Protocol 2.0 bus on a serial port.
#[derive(Debug)]
pub struct DxlBus {
    bus: Bus<Vec<u8>, Vec<u8>>,
    baud: u32,
    /// The longest return delay of the servos on it.
    pub return_delay: Duration,
    /// How long past the packets' own time an answer may take.
    pub slack: Duration,
}

/// Buffer size for packets: a Sync Write to 253 servos with stuffing fits.
const BUFFER: usize = 2048;

impl DxlBus {
    /// Opens `path` at `baud` (raw 8N1).
    pub fn open(path: &Path, baud: u32, slack: Duration) -> std::io::Result<DxlBus> {
        let bus = Bus::open_with_buffers(path, baud, vec![0; BUFFER], vec![0; BUFFER])?;
        Ok(DxlBus {
            bus,
            baud,
            // Until the servos' Return Delay Time is read: the factory value, 500 µs.
            return_delay: Duration::from_micros(500),
            slack,
        })
    }

    /// The baud rate.
    pub fn baud(&self) -> u32 {
        self.baud
    }

    /// The time `bytes` take on the wire.
    pub fn wire(&self, bytes: usize) -> Duration {
        Duration::from_nanos((bytes as u64 * 10 * 1_000_000_000).div_ceil(u64::from(self.baud)))
    }

    /// Sends one instruction to `id` and waits for its status with `answer` parameter
    /// bytes.
    pub fn transfer(
        &mut self,
        id: u8,
        instruction: u8,
        params: &[u8],
        answer: usize,
    ) -> Result<Status, BusError> {
        self.bus
            .write_instruction(id, instruction, params.len(), |b| b.copy_from_slice(params))?;
        let wait = self.wire(instruction_bytes(params.len()) + status_bytes(answer))
            + self.return_delay
            + self.slack;
        let status = self.status(Instant::now() + wait, wait)?;
        if status.id != id {
            return Err(BusError::WrongId(status.id));
        }
        Ok(status)
    }

    /// Pings `id`: its model number and firmware version.
    pub fn ping(&mut self, id: u8) -> Result<(u16, u8), BusError> {
        let s = self.transfer(id, instruction_id::PING, &[], 3)?;
        if s.params.len() != 3 {
            return Err(BusError::Length {
                got: s.params.len(),
                expected: 3,
            });
        }
        Ok((u16::from_le_bytes([s.params[0], s.params[1]]), s.params[2]))
    }

    /// Reads `len` bytes at `address` of `id`.
    pub fn read(&mut self, id: u8, address: u16, len: u16) -> Result<Status, BusError> {
        let [a0, a1] = address.to_le_bytes();
        let [l0, l1] = len.to_le_bytes();
        self.transfer(id, instruction_id::READ, &[a0, a1, l0, l1], len.into())
    }

    /// Writes one byte at `address` of `id` and waits for the servo's answer.
    pub fn write_u8(&mut self, id: u8, address: u16, value: u8) -> Result<Status, BusError> {
        let [a0, a1] = address.to_le_bytes();
        self.transfer(id, instruction_id::WRITE, &[a0, a1, value], 0)
    }

    /// One Sync Write of a 4-byte value per servo at `address` (no answers: broadcast).
    pub fn sync_write_u32(
        &mut self,
        address: u16,
        data: &[SyncWriteData<[u8; 4]>],
    ) -> Result<(), BusError> {
        self.bus.sync_write(address, 4, data)?;
        Ok(())
    }

    /// One Sync Read of `len` bytes at `address` from `ids`: each servo's status in order, or
    /// why it is missing. The whole read is bounded by the packets' time, every servo's
    /// return delay and the slack.
    pub fn sync_read(
        &mut self,
        ids: &[u8],
        address: u16,
        len: u16,
        out: &mut Vec<Result<Status, BusError>>,
    ) -> Result<(), BusError> {
        out.clear();
        let [a0, a1] = address.to_le_bytes();
        let [l0, l1] = len.to_le_bytes();
        self.bus.write_instruction(
            packet_id::BROADCAST,
            instruction_id::SYNC_READ,
            4 + ids.len(),
            |b| {
                b[..4].copy_from_slice(&[a0, a1, l0, l1]);
                b[4..].copy_from_slice(ids);
            },
        )?;
        let wait = self
            .wire(instruction_bytes(4 + ids.len()) + ids.len() * status_bytes(len.into()))
            + self.return_delay * ids.len() as u32
            + self.slack;
        let deadline = Instant::now() + wait;
        for &id in ids {
            let got = match self.status(deadline, wait) {
                Ok(s) if s.id != id => Err(BusError::WrongId(s.id)),
                Ok(s) if s.params.len() != usize::from(len) => Err(BusError::Length {
                    got: s.params.len(),
                    expected: len.into(),
                }),
                other => other,
            };
            out.push(got);
        }
        Ok(())
    }

    /// The next status packet before `deadline` (`wait` names it in the error).
    fn status(&mut self, deadline: Instant, wait: Duration) -> Result<Status, BusError> {
        match self.bus.read_status_response_deadline(deadline) {
            Ok(p) => Ok(Status {
                id: p.packet_id(),
                error: p.error(),
                params: p.parameters().to_vec(),
            }),
            Err(ReadError::Io(e)) if e.kind() == std::io::ErrorKind::TimedOut => {
                Err(BusError::Silent(wait))
            }
            Err(e) => Err(BusError::Read(e)),
        }
    }
}
