//! Parquet's RLE / bit-packing hybrid encoding of small values (dictionary indices of up to
//! 8 bits), as a dictionary-encoded data page holds them.
//!
//! A run of at least eight equal values is one RLE run (a header and the value); the
//! values between such runs are bit-packed in groups of eight, the last group padded with
//! zeros (the page's value count says where the values end). A bit-packed run before an
//! RLE run takes values from the run's start until it holds whole groups.

/// The shortest run of equal values written as an RLE run rather than bit-packed.
const MIN_RUN: usize = 8;

/// Appends `values`, each below `2^bit_width` (`bit_width` in `0..=8`), hybrid-encoded to
/// `out` (without the bit-width byte a data page starts with).
pub fn encode(values: &[u8], bit_width: u8, out: &mut Vec<u8>) {
    debug_assert!(bit_width <= 8);
    debug_assert!(
        values
            .iter()
            .all(|&v| bit_width == 8 || v >> bit_width == 0)
    );
    let n = values.len();
    let (mut literal, mut i) = (0, 0);
    while i < n {
        let v = values[i];
        let mut j = i + 1;
        while j < n && values[j] == v {
            j += 1;
        }
        if j - i >= MIN_RUN {
            let borrow = (8 - (i - literal) % 8) % 8;
            if j - i - borrow >= MIN_RUN {
                bit_packed(&values[literal..i + borrow], bit_width, out);
                rle(v, j - i - borrow, bit_width, out);
                literal = j;
            }
        }
        i = j;
    }
    bit_packed(&values[literal..], bit_width, out);
}

/// Appends one RLE run of `count` times `value` to `out` (any count; a whole page of one
/// value).
pub fn rle(value: u8, count: usize, bit_width: u8, out: &mut Vec<u8>) {
    varint((count as u64) << 1, out);
    if bit_width > 0 {
        out.push(value);
    }
}

/// A bit-packed run of `values` (none: nothing), padded with zeros to whole groups of 8.
fn bit_packed(values: &[u8], bit_width: u8, out: &mut Vec<u8>) {
    if values.is_empty() {
        return;
    }
    let groups = values.len().div_ceil(8);
    varint(((groups as u64) << 1) | 1, out);
    let w = bit_width as u32;
    if w == 8 {
        out.extend_from_slice(values);
        out.resize(out.len() + groups * 8 - values.len(), 0);
        return;
    }
    for group in values.chunks(8) {
        // Eight values of `w` bits are `w` bytes, least significant bits first.
        let mut bits = 0u64;
        for (k, &v) in group.iter().enumerate() {
            bits |= (v as u64) << (k as u32 * w);
        }
        out.extend_from_slice(&bits.to_le_bytes()[..w as usize]);
    }
}

/// An unsigned LEB128 varint.
fn varint(mut x: u64, out: &mut Vec<u8>) {
    while x >= 0x80 {
        out.push((x as u8) | 0x80);
        x >>= 7;
    }
    out.push(x as u8);
}

/// Bits needed for values up to `max`.
pub fn bit_width(max: u32) -> u8 {
    (32 - max.leading_zeros()) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Decodes `n` values of the hybrid encoding (the format's definition, run by run).
    fn decode(mut data: &[u8], bit_width: u8, n: usize) -> Vec<u8> {
        let mut out = Vec::new();
        while out.len() < n {
            let (mut header, mut shift) = (0u64, 0);
            loop {
                let b = data[0];
                data = &data[1..];
                header |= ((b & 0x7f) as u64) << shift;
                shift += 7;
                if b < 0x80 {
                    break;
                }
            }
            if header & 1 == 0 {
                let value = if bit_width > 0 { data[0] } else { 0 };
                data = &data[(bit_width > 0) as usize..];
                out.extend(std::iter::repeat_n(value, (header >> 1) as usize));
            } else {
                let count = (header >> 1) as usize * 8;
                let bytes = count * bit_width as usize / 8;
                for k in 0..count {
                    let bit = k * bit_width as usize;
                    let mut v = 0u16;
                    for b in 0..bit_width as usize {
                        let at = bit + b;
                        v |= (((data[at / 8] >> (at % 8)) & 1) as u16) << b;
                    }
                    out.push(v as u8);
                }
                data = &data[bytes..];
            }
        }
        assert!(data.is_empty(), "bytes left after {n} values");
        out.truncate(n);
        out
    }

    fn round_trip(values: &[u8], bit_width: u8) -> Vec<u8> {
        let mut out = Vec::new();
        encode(values, bit_width, &mut out);
        assert_eq!(decode(&out, bit_width, values.len()), values);
        out
    }

    #[test]
    fn every_mix_of_runs_and_literals_decodes_to_its_values() {
        // A fixed pseudo-random sequence of runs of every length around the thresholds.
        let mut seed = 0x9e37_79b9_u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed
        };
        for bit_width in 0..=8u8 {
            let mask = if bit_width == 8 {
                0xff
            } else {
                (1u32 << bit_width) - 1
            };
            let mut values = Vec::new();
            for _ in 0..400 {
                let v = (next() & mask) as u8;
                let len = [1, 2, 7, 8, 9, 15, 16, 17, 40][next() as usize % 9];
                values.extend(std::iter::repeat_n(v, len));
                for n in 0..values.len().min(70) {
                    round_trip(&values[..n], bit_width);
                }
            }
            round_trip(&values, bit_width);
        }
    }

    #[test]
    fn long_runs_are_rle_and_mixed_values_are_bit_packed() {
        // 1000 equal values: one RLE run, header 2000 as a varint, then the value.
        assert_eq!(round_trip(&[3; 1000], 2), vec![0xd0, 0x0f, 3]);
        // Width 0: the header only.
        assert_eq!(round_trip(&[0; 20], 0), vec![40]);
        // Eight different values: one bit-packed group of 3 bytes, LSB first.
        assert_eq!(
            round_trip(&[0, 1, 2, 3, 4, 5, 6, 7], 3),
            vec![3, 0b1000_1000, 0b1100_0110, 0b1111_1010]
        );
        // Three literals then a run: the run lends five values to fill the group.
        let mut v = vec![1, 2, 3];
        v.extend([0; 13]);
        assert_eq!(round_trip(&v, 2), vec![3, 0b0011_1001, 0, 16, 0]);
    }

    #[test]
    fn widths_are_the_bits_of_the_largest_value() {
        assert_eq!(
            [0, 1, 2, 3, 4, 10, 255].map(bit_width),
            [0, 1, 2, 2, 3, 4, 8]
        );
    }
}
