//! A message: `bits` values in {0, 1} from one sender, and its index, the
//! bits read as a binary number (bit 0 most significant).

/// Largest message size we accept (2^16 distinct messages).
pub const MAX_BITS: usize = 16;

/// The index of a message read as a binary number, bit 0 most significant.
///
/// ```
/// use disco_core::communication::message::{message_bits, message_index};
/// assert_eq!(message_index(&[1.0, 0.0, 1.0]), 5);
/// assert_eq!(message_bits(5, 3), "101");
/// ```
pub fn message_index(bits: &[f32]) -> usize {
    bits.iter().fold(0, |acc, &b| (acc << 1) | usize::from(b > 0.5))
}

/// A message index as its bit string, bit 0 (the most significant, as
/// [`message_index`] reads it) first: `message_bits(4, 3)` is `100`.
pub fn message_bits(index: usize, bits: usize) -> String {
    (0..bits)
        .rev()
        .map(|b| if index >> b & 1 == 1 { '1' } else { '0' })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_index_reads_bits_most_significant_first() {
        assert_eq!(message_index(&[1.0, 0.0, 1.0]), 5);
        assert_eq!(message_index(&[0.0, 0.0]), 0);
        assert_eq!(message_index(&[1.0; 8]), 255);
    }

    #[test]
    fn message_bits_is_message_index_inverse() {
        for bits in 1..=6 {
            for i in 0..(1usize << bits) {
                let s = message_bits(i, bits);
                let v: Vec<f32> = s.chars().map(|c| if c == '1' { 1.0 } else { 0.0 }).collect();
                assert_eq!(message_index(&v), i, "{s}");
            }
        }
    }
}
