//! Which satellite takes which pixel (docs/design.md, Image and reference trajectories). The thesis's fixed order
//! (satellite k → pixel k, in glyph drawing order) is the baseline; the improvement
//! here assigns pixels to minimize the summed squared distance between where each
//! satellite will be when deployment ends and where its pixel's reference is then.
//!
//! Every agent computes the assignment alike from the scenario alone (nominal launch
//! plan, no navigation data), so no coordinator is needed: satellite k released at
//! t_k = k Δt with Δv in the carrier's orbital frame follows, relative to the carrier,
//! the HCW solution (eq. 2–3) from x0 = [0, 0, 0, Δv]; at the end of deployment T the
//! predicted cloud (centred) is matched to the centred pixel references at phase ω0 T
//! by the Kuhn–Munkres (Hungarian) algorithm.

use crate::hcw;
use crate::reference::{pixel_reference, Phase};
use crate::V3;
use nalgebra::Vector6;
use pathfinding::prelude::{kuhn_munkres_min, Matrix};

/// Predicted positions (relative to their centroid) of `n` satellites released from a
/// carrier on a circular orbit with rate ω every `interval` s at velocity `dv` (m/s,
/// carrier's orbital frame), at time T = (n − 1)·interval.
pub fn nominal_cloud(n: usize, interval: f64, dv: V3, omega: f64) -> Vec<V3> {
    let t_end = (n.saturating_sub(1)) as f64 * interval;
    let x0 = Vector6::new(0.0, 0.0, 0.0, dv.x, dv.y, dv.z);
    let mut p: Vec<V3> = (0..n)
        .map(|k| {
            let s = hcw::propagate(&x0, omega, t_end - k as f64 * interval);
            V3::new(s[0], s[1], s[2])
        })
        .collect();
    let c = p.iter().fold(V3::zeros(), |a, b| a + b) / n.max(1) as f64;
    for q in &mut p {
        *q -= c;
    }
    p
}

/// The assignment satellite → pixel minimizing Σ |cloud_k − ref_σ(k)|² (positions in
/// metres, rounded to millimetres for the integer Hungarian algorithm).
pub fn nearest_assignment(cloud: &[V3], pixels: &[[f64; 2]], phase: &Phase) -> Vec<usize> {
    let n = cloud.len().min(pixels.len());
    let refs: Vec<V3> = pixels[..n]
        .iter()
        .map(|p| pixel_reference(*p, phase).p)
        .collect();
    let c = refs.iter().fold(V3::zeros(), |a, b| a + b) / n.max(1) as f64;
    let weights = Matrix::from_fn(n, n, |(i, j)| {
        let d = cloud[i] - (refs[j] - c);
        (d.norm_squared() * 1e-3).round() as i64 // m² → 1e3 m² units: no overflow
    });
    kuhn_munkres_min(&weights).1
}

/// Total squared distance of an assignment, m².
pub fn cost(cloud: &[V3], pixels: &[[f64; 2]], phase: &Phase, assign: &[usize]) -> f64 {
    let refs: Vec<V3> = pixels
        .iter()
        .map(|p| pixel_reference(*p, phase).p)
        .collect();
    let c = refs.iter().fold(V3::zeros(), |a, b| a + b) / refs.len().max(1) as f64;
    cloud
        .iter()
        .zip(assign)
        .map(|(q, &j)| (q - (refs[j] - c)).norm_squared())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_is_a_permutation_no_worse_than_identity_or_any_swap() {
        let omega = 1.1384e-3;
        let pixels: Vec<[f64; 2]> = (0..12)
            .map(|k| [700.0 * (k % 4) as f64, 700.0 * (k / 4) as f64])
            .collect();
        let cloud = nominal_cloud(12, 20.0, V3::new(1.5, 0.0, 0.0), omega);
        let ph = Phase {
            psi: omega * 220.0,
            omega,
        };
        let a = nearest_assignment(&cloud, &pixels, &ph);
        let mut sorted = a.clone();
        sorted.sort();
        assert_eq!(sorted, (0..12).collect::<Vec<_>>());
        let best = cost(&cloud, &pixels, &ph, &a);
        let id: Vec<usize> = (0..12).collect();
        assert!(best <= cost(&cloud, &pixels, &ph, &id) + 1.0);
        for i in 0..12 {
            for j in 0..12 {
                let mut b = a.clone();
                b.swap(i, j);
                assert!(best <= cost(&cloud, &pixels, &ph, &b) + 1.0);
            }
        }
    }

    #[test]
    fn nominal_cloud_is_an_along_track_train() {
        // Along-track release, short deployment (ωt ≪ 1): x(t) ≈ Δv t (eq. 2 to first
        // order), so the earliest released satellite is furthest ahead, 30 m per 20 s.
        let c = nominal_cloud(5, 20.0, V3::new(1.5, 0.0, 0.0), 1.1384e-3);
        for k in 1..5 {
            let gap = c[k - 1].x - c[k].x;
            assert!((gap - 30.0).abs() < 3.0, "{c:?}");
        }
    }

    /// Every permutation of 0..n (Heap's algorithm).
    fn permutations(n: usize) -> Vec<Vec<usize>> {
        fn heap(k: usize, a: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
            if k <= 1 {
                out.push(a.clone());
                return;
            }
            for i in 0..k {
                heap(k - 1, a, out);
                let j = if k.is_multiple_of(2) { i } else { 0 };
                a.swap(j, k - 1);
            }
        }
        let mut out = Vec::new();
        heap(n, &mut (0..n).collect(), &mut out);
        out
    }

    #[test]
    fn nearest_is_the_optimum_of_a_brute_force_search() {
        // Up to 8 satellites every assignment can be tried (8! = 40320): the Hungarian
        // result must cost no more than the best of them (up to its millimetre-square
        // rounding, ≤ 0.5e3 m² per satellite), for several release directions and phases.
        let omega = 1.1384e-3;
        assert_eq!(permutations(4).len(), 24);
        for n in 2..=8usize {
            let pixels: Vec<[f64; 2]> = (0..n)
                .map(|k| {
                    [
                        700.0 * (k % 3) as f64,
                        700.0 * (k / 3) as f64 - 350.0 * (k % 2) as f64,
                    ]
                })
                .collect();
            for (dv, t_phase) in [
                (V3::new(1.5, 0.0, 0.0), 220.0),
                (V3::new(1.0, 0.6, -0.3), 1500.0),
                (V3::new(0.2, -1.2, 0.8), 4000.0),
            ] {
                let cloud = nominal_cloud(n, 20.0, dv, omega);
                let ph = Phase {
                    psi: omega * t_phase,
                    omega,
                };
                let a = nearest_assignment(&cloud, &pixels, &ph);
                let got = cost(&cloud, &pixels, &ph, &a);
                let costs: Vec<f64> = permutations(n)
                    .iter()
                    .map(|p| cost(&cloud, &pixels, &ph, p))
                    .collect();
                let best = costs.iter().cloned().fold(f64::INFINITY, f64::min);
                let worst = costs.iter().cloned().fold(0.0, f64::max);
                assert!(
                    got <= best + 0.5e3 * n as f64,
                    "n = {n}, dv {dv:?}: Hungarian {got:.0} m² vs optimum {best:.0} m²"
                );
                // The choice matters: the assignments do not all cost the same (at
                // n = 4 the worst costs only 1.07–1.2 × the best: the pixels are close
                // together against the cloud's spread).
                assert!(worst > best, "n = {n}: {best:.0} … {worst:.0} m²");
            }
        }
    }
}
