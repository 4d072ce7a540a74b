//! The packet CRC: CRC-16/XMODEM (poly 0x1021, init 0, no reflection), sent high byte first.

use crc::{Crc, Digest, CRC_16_XMODEM};

/// The RoboClaw packet CRC algorithm.
pub const PACKET_CRC: Crc<u16> = Crc::<u16>::new(&CRC_16_XMODEM);

/// CRC of one contiguous byte run (a write frame without its CRC, or addr+cmd+reply data).
pub fn crc16(bytes: &[u8]) -> u16 {
    PACKET_CRC.checksum(bytes)
}

/// A running CRC, for replies whose CRC covers the sent address and command plus the data.
pub fn digest() -> Digest<'static, u16> {
    PACKET_CRC.digest()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catalogue_check_value_matches_xmodem() {
        assert_eq!(crc16(b"123456789"), 0x31C3);
    }

    #[test]
    fn crc_over_frame_including_its_crc_leaves_zero_residue() {
        let frame = [0x80, 0x20, 0x40, 0x00];
        let crc = crc16(&frame);
        assert_eq!(crc, 0x5632);
        let mut with_crc = frame.to_vec();
        with_crc.extend_from_slice(&crc.to_be_bytes());
        assert_eq!(crc16(&with_crc), 0);
    }

    #[test]
    fn running_digest_equals_one_shot_crc() {
        let mut d = digest();
        d.update(&[0x80, 0x10]);
        d.update(&[0x00, 0x01, 0xE2, 0x40, 0x00]);
        assert_eq!(d.finalize(), 0x0454);
    }
}
