//! The safety model (`PROTOCOL.md` §13) tried as an attacker would: each finding of issue
//! #17 that the device core answers, replayed through the device core over a real UDP
//! socket on loopback (crafted bytes from other sockets), and over CAN node ids in-process.

mod can;
mod rig;
mod udp;
