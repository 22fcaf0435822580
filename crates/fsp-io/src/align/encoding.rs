//! The text of an alignment file's bytes: UTF-8, UTF-16 or Latin-1.

use super::{err, AlignError};

/// The text of an alignment file's bytes: UTF-8 (byte-order mark optional), UTF-16 LE/BE with a
/// byte-order mark (or without one when the second byte is 0, as in `F\0i\0`), else Latin-1 (as
/// Praat reads text that is not UTF-8).
pub fn decode_text(bytes: &[u8]) -> Result<String, AlignError> {
    let utf16 = |body: &[u8], le: bool| -> Result<String, AlignError> {
        if body.len() % 2 == 1 {
            return err(
                1,
                "UTF-16 text with an odd number of bytes (truncated file?)",
            );
        }
        let units = body.chunks_exact(2).map(|c| {
            if le {
                u16::from_le_bytes([c[0], c[1]])
            } else {
                u16::from_be_bytes([c[0], c[1]])
            }
        });
        let mut s = String::with_capacity(body.len() / 2);
        let mut line = 1;
        for c in char::decode_utf16(units) {
            match c {
                Ok(c) => {
                    if c == '\n' {
                        line += 1;
                    }
                    s.push(c)
                }
                Err(_) => return err(line, "invalid UTF-16 (an unpaired surrogate)"),
            }
        }
        Ok(s)
    };
    if let Some(b) = bytes.strip_prefix(&[0xEF, 0xBB, 0xBF]) {
        return match std::str::from_utf8(b) {
            Ok(s) => Ok(s.to_string()),
            Err(e) => {
                let line = 1 + b[..e.valid_up_to()].iter().filter(|&&c| c == b'\n').count();
                err(line, "invalid UTF-8 after a UTF-8 byte-order mark")
            }
        };
    }
    if let Some(b) = bytes.strip_prefix(&[0xFF, 0xFE]) {
        return utf16(b, true);
    }
    if let Some(b) = bytes.strip_prefix(&[0xFE, 0xFF]) {
        return utf16(b, false);
    }
    if bytes.len() >= 2 && bytes[0] != 0 && bytes[1] == 0 {
        return utf16(bytes, true);
    }
    if bytes.len() >= 2 && bytes[0] == 0 && bytes[1] != 0 {
        return utf16(bytes, false);
    }
    match std::str::from_utf8(bytes) {
        Ok(s) => Ok(s.to_string()),
        Err(_) => Ok(bytes.iter().map(|&b| b as char).collect()),
    }
}
