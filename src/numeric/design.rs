//! Latin-hypercube designs in the unit box: `n` points in `[0, 1)^dim` with exactly one point in
//! each of the `n` equal cells of every axis. The rolling contact fit draws its extra starts from
//! one and the rolling-schedule optimiser its design points.
//!
//! Written by hand because it is a dozen lines over `rand`, and because the seeded outputs of the
//! two callers depend on the exact order in which random numbers are drawn: each caller keeps
//! its historical order ([`Draws`]), so a committed fit or optimum is reproduced bit for bit.

use rand::seq::SliceRandom;
use rand::Rng;

/// The order in which each axis consumes the random stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Draws {
    /// Shuffle the cells first, then draw each point's offset within its cell, in point order
    /// (the contact fit's starts).
    CellsFirst,
    /// Draw an offset in every cell in cell order first, then shuffle the values over the points
    /// (the rolling optimiser's design).
    OffsetsFirst,
}

/// `n` Latin-hypercube points in `[0, 1)^dim` from `rng`, axis by axis in the order `draws`.
pub fn latin_hypercube<R: Rng + ?Sized>(
    n: usize,
    dim: usize,
    draws: Draws,
    rng: &mut R,
) -> Vec<Vec<f64>> {
    let mut pts = vec![vec![0.0; dim]; n];
    for d in 0..dim {
        match draws {
            Draws::CellsFirst => {
                let mut cells: Vec<usize> = (0..n).collect();
                cells.shuffle(rng);
                for (p, c) in pts.iter_mut().zip(cells) {
                    p[d] = (c as f64 + rng.random::<f64>()) / n as f64;
                }
            }
            Draws::OffsetsFirst => {
                let mut strata: Vec<f64> = (0..n)
                    .map(|k| (k as f64 + rng.random::<f64>()) / n as f64)
                    .collect();
                strata.shuffle(rng);
                for (p, s) in pts.iter_mut().zip(strata) {
                    p[d] = s;
                }
            }
        }
    }
    pts
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::SeedableRng;

    #[test]
    fn one_point_per_cell_and_axis_inside_the_box() {
        for draws in [Draws::CellsFirst, Draws::OffsetsFirst] {
            let pts = latin_hypercube(7, 3, draws, &mut StdRng::seed_from_u64(1));
            assert_eq!(pts.len(), 7);
            for d in 0..3 {
                let mut cells: Vec<usize> = pts
                    .iter()
                    .map(|p| {
                        assert!((0.0..1.0).contains(&p[d]), "{draws:?}: {}", p[d]);
                        (p[d] * 7.0) as usize
                    })
                    .collect();
                cells.sort_unstable();
                assert_eq!(cells, (0..7).collect::<Vec<_>>(), "{draws:?}, axis {d}");
            }
        }
    }

    #[test]
    fn seeded_and_the_two_orders_differ() {
        let run = |draws| latin_hypercube(5, 2, draws, &mut StdRng::seed_from_u64(3));
        assert_eq!(run(Draws::CellsFirst), run(Draws::CellsFirst));
        assert_ne!(run(Draws::CellsFirst), run(Draws::OffsetsFirst));
        assert!(
            latin_hypercube(0, 4, Draws::OffsetsFirst, &mut StdRng::seed_from_u64(3)).is_empty()
        );
    }
}
