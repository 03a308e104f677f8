//! One definition of a wire code table: a field-less enum whose discriminants are the code
//! bytes the wire carries, written once and read both ways.
//!
//! [`MessageType`](super::MessageType), [`AckResult`](super::AckResult) and the device's
//! [`Mode`](crate::device::Mode) are such tables. Each used to repeat its codes in a
//! hand-written `from_u8` match (and `MessageType` a third time in `ALL`), so a code added to
//! the enum and forgotten in the match decoded as unknown; here the enum, `ALL` and `from_u8`
//! come from the same list.

/// Defines `enum $name` as `#[repr(u8)]` with the given variants and codes, and on it
///
/// - `pub const ALL: [$name; N]`: every variant, in the order written;
/// - `pub const fn from_u8(code: u8) -> Option<$name>`: the variant of a code byte, `None`
///   for a code the list does not define.
///
/// Attributes and doc comments on the enum and on each variant are kept. Encoding is the
/// cast `variant as u8`.
macro_rules! code_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $(
                $(#[$variant_meta:meta])*
                $variant:ident = $code:literal
            ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(u8)]
        $vis enum $name {
            $(
                $(#[$variant_meta])*
                $variant = $code,
            )+
        }

        impl $name {
            /// Every variant, in the order of their definition.
            pub const ALL: [$name; [$($code),+].len()] = [$($name::$variant),+];

            /// The variant with code byte `code`, `None` if this version defines none.
            pub const fn from_u8(code: u8) -> Option<$name> {
                match code {
                    $($code => Some($name::$variant),)+
                    _ => None,
                }
            }
        }
    };
}

pub(crate) use code_enum;

#[cfg(test)]
mod tests {
    use crate::device::Mode;
    use crate::message::{AckResult, MessageType};

    /// Every byte decodes to the one variant whose cast it is, or to nothing; `ALL` holds each
    /// variant once.
    macro_rules! check_table {
        ($name:ident, $count:expr) => {{
            let mut found = 0;
            for byte in 0..=u8::MAX {
                match $name::from_u8(byte) {
                    Some(v) => {
                        assert_eq!(v as u8, byte, "{}", stringify!($name));
                        assert_eq!(
                            $name::ALL.iter().filter(|&&a| a == v).count(),
                            1,
                            "{}",
                            stringify!($name)
                        );
                        found += 1;
                    }
                    None => assert!(
                        $name::ALL.iter().all(|&a| a as u8 != byte),
                        "{}: {byte} is in ALL but does not decode",
                        stringify!($name)
                    ),
                }
            }
            assert_eq!(
                (found, $name::ALL.len()),
                ($count, $count),
                "{}",
                stringify!($name)
            );
        }};
    }

    #[test]
    fn code_tables_decode_exactly_their_codes() {
        check_table!(MessageType, 9);
        check_table!(AckResult, 7);
        check_table!(Mode, 5);
        assert_eq!(MessageType::from_u8(0x21), Some(MessageType::CommandAck));
        assert_eq!(AckResult::from_u8(5), Some(AckResult::Unauthenticated));
        assert_eq!(AckResult::from_u8(6), Some(AckResult::WrongStop));
        assert_eq!(Mode::from_u8(4), Some(Mode::EmergencyStop));
    }
}
