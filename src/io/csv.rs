//! Number formatting for the CSV rows `simulate` writes (each robot's trajectory): the exact text of `format!("{v:.N}")`
//! and `format!("{v}")`, built without the formatting machinery.
//!
//! Why by hand: a 10-s inchworm run is 10 001 rows of five numbers, and std's `{:.6}` (exact,
//! through its generic Grisu/Dragon digit generation, one `write_str` per piece) took about
//! 8 ms of the 13 ms the whole process spent on the CPU: more than ten times the simulation.
//! The crates that format floats fast (ryu, dtoa) write the *shortest* round-trip digits, not a
//! fixed number of decimals, which is what the CSV contract has. Scaling by 10^N and rounding to
//! an integer gives the same digits whenever that rounding cannot be ambiguous; the few values
//! where it can (within a few ulps of a half-way point, or too large for an exact integer, or
//! not finite) fall back to std, so the text is always std's own.

use std::io::Write;

/// Powers of ten up to 10^9, each exact in `f64`.
const POW10: [f64; 10] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];

/// Scaled values at or above this go to std: below it an `f64` is an exact integer with room
/// for the rounding test (ulp ≤ 1/8).
const EXACT: f64 = (1u64 << 49) as f64;

/// Bytes gathered before a write: one `write` of this size bypasses the output's own buffer,
/// so each byte is copied once on its way to the kernel.
const CHUNK: usize = 64 * 1024;

/// CSV rows written to `w` in chunks: cells separated by commas, each row ended by a newline.
pub struct Rows<'w> {
    w: &'w mut dyn Write,
    buf: Vec<u8>,
    /// Whether the next cell is the first of its row (no comma before it).
    first: bool,
}

impl<'w> Rows<'w> {
    /// Rows appended to what `w` has received so far (its header).
    pub fn new(w: &'w mut dyn Write) -> Self {
        Rows {
            w,
            buf: Vec::with_capacity(CHUNK + 1024),
            first: true,
        }
    }

    fn sep(&mut self) {
        if !std::mem::take(&mut self.first) {
            self.buf.push(b',');
        }
    }

    /// A cell of `v` with `decimals` (≤ 9) digits after the point (`{v:.decimals$}`).
    pub fn fixed(&mut self, v: f64, decimals: usize) -> &mut Self {
        self.sep();
        push_fixed(&mut self.buf, v, decimals);
        self
    }

    /// A cell of `v` in shortest round-trip form (`{v}`).
    pub fn shortest(&mut self, v: f64) -> &mut Self {
        self.sep();
        push_shortest(&mut self.buf, v);
        self
    }

    /// Ends the row, writing the rows gathered once they fill a chunk.
    ///
    /// # Errors
    /// The write's.
    pub fn end(&mut self) -> std::io::Result<()> {
        self.buf.push(b'\n');
        self.first = true;
        if self.buf.len() >= CHUNK {
            self.w.write_all(&self.buf)?;
            self.buf.clear();
        }
        Ok(())
    }

    /// Writes the rows still gathered.
    ///
    /// # Errors
    /// The write's.
    pub fn finish(mut self) -> std::io::Result<()> {
        self.w.write_all(&self.buf)?;
        self.buf.clear();
        Ok(())
    }
}

/// Appends `v` with `decimals` (≤ 9) digits after the point, as `{v:.decimals$}` writes it.
fn push_fixed(out: &mut Vec<u8>, v: f64, decimals: usize) {
    let scale = POW10[decimals];
    let y = v.abs() * scale;
    // `y` is the exact product rounded once (≤ ½ ulp off); when its fractional part is more
    // than an ulp away from ½, the exact product rounds to the same integer as `y`. (The cast
    // truncates, in one instruction where `floor` and `round` are library calls; below
    // `EXACT` it and the subtraction are exact.)
    let whole = y as u64;
    let frac = y - whole as f64;
    if y.is_nan() || y >= EXACT || (frac - 0.5).abs() <= 2.0 * f64::EPSILON * y {
        // Writing into a `Vec` cannot fail.
        let _ = write!(out, "{v:.decimals$}");
        return;
    }
    let n = whole + u64::from(frac > 0.5);
    // std writes the sign of every negative value, `-0.000000` included.
    if v.is_sign_negative() {
        out.push(b'-');
    }
    let unit = scale as u64;
    push_digits(out, n / unit, 1);
    if decimals > 0 {
        out.push(b'.');
        push_digits(out, n % unit, decimals);
    }
}

/// Appends `v` as `{v}` writes it (shortest round-trip digits); whole numbers, such as the
/// inchworm's drive voltage in kV, without the digit search.
fn push_shortest(out: &mut Vec<u8>, v: f64) {
    if v == v.trunc() && v.abs() < 1e15 {
        if v.is_sign_negative() {
            out.push(b'-');
        }
        push_digits(out, v.abs() as u64, 1);
    } else {
        // Writing into a `Vec` cannot fail.
        let _ = write!(out, "{v}");
    }
}

/// "00" to "99": two digits per division.
const PAIRS: &[u8; 200] = b"\
    0001020304050607080910111213141516171819\
    2021222324252627282930313233343536373839\
    4041424344454647484950515253545556575859\
    6061626364656667686970717273747576777879\
    8081828384858687888990919293949596979899";

/// Appends the decimal digits of `n`, zero-padded to at least `width` (≤ 20) digits.
fn push_digits(out: &mut Vec<u8>, mut n: u64, width: usize) {
    let mut buf = [b'0'; 20];
    let mut i = buf.len();
    while n >= 100 {
        let d = (n % 100) as usize * 2;
        n /= 100;
        i -= 2;
        buf[i..i + 2].copy_from_slice(&PAIRS[d..d + 2]);
    }
    if n >= 10 {
        let d = n as usize * 2;
        i -= 2;
        buf[i..i + 2].copy_from_slice(&PAIRS[d..d + 2]);
    } else {
        i -= 1;
        buf[i] = b'0' + n as u8;
    }
    out.extend_from_slice(&buf[i.min(buf.len() - width)..]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn fixed(v: f64, d: usize) -> String {
        let mut s = Vec::new();
        push_fixed(&mut s, v, d);
        String::from_utf8(s).unwrap()
    }

    fn shortest(v: f64) -> String {
        let mut s = Vec::new();
        push_shortest(&mut s, v);
        String::from_utf8(s).unwrap()
    }

    #[test]
    fn fixed_is_std_text_on_edges() {
        let edges = [
            0.0,
            -0.0,
            1e-9,
            -1e-9,
            0.5e-6,
            -0.5e-6,
            0.0000005,
            0.0000015,
            0.0000025,
            1.0000005,
            2.5,
            0.125,
            0.000_000_499_999_999,
            123_456.789_012_345_5,
            9.999_999_5,
            -9.999_999_5,
            1e9,
            1e12,
            1e15,
            4e14 + 0.5,
            f64::MAX,
            f64::MIN_POSITIVE,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for v in edges {
            for d in 0..10 {
                assert_eq!(fixed(v, d), format!("{v:.d$}"), "{v:e} with {d} decimals");
            }
        }
    }

    #[test]
    fn fixed_is_std_text_on_random_values() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for _ in 0..200_000 {
            let mag = 10f64.powf(rng.random_range(-8.0..12.0));
            let v = if rng.random_bool(0.5) { mag } else { -mag };
            // Also values on a grid of half-steps, where rounding is ambiguous.
            let d = rng.random_range(0..10);
            let half = (v * POW10[d]).trunc() / POW10[d] + 0.5 / POW10[d];
            for x in [v, half] {
                assert_eq!(fixed(x, d), format!("{x:.d$}"), "{x:e} with {d} decimals");
            }
        }
    }

    #[test]
    fn rows_over_many_chunks_are_the_formatted_lines() {
        let mut got = Vec::new();
        let mut want = String::new();
        let mut rows = Rows::new(&mut got);
        for i in 0..20_000 {
            let (t, x) = (f64::from(i) * 1e-3, (f64::from(i) * 0.37).sin() * 40.0);
            rows.fixed(t, 6).fixed(x, 4).shortest(9.0).end().unwrap();
            want.push_str(&format!("{t:.6},{x:.4},9\n"));
        }
        rows.finish().unwrap();
        assert!(want.len() > 5 * CHUNK);
        assert_eq!(String::from_utf8(got).unwrap(), want);
    }

    #[test]
    fn shortest_is_std_text() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(8);
        let mut vals = vec![0.0, -0.0, 9.0, -9.0, 0.1, 1e15, 1e16, 123.456, f64::NAN];
        vals.extend((0..10_000).map(|_| rng.random_range(-1e4..1e4_f64).round()));
        vals.extend((0..10_000).map(|_| rng.random_range(-1e4..1e4_f64)));
        for v in vals {
            assert_eq!(shortest(v), format!("{v}"), "{v:e}");
        }
    }
}
