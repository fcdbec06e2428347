//! The five terms of the training loss (paper §4.3, SPEC §7). Every function takes image
//! positions in units of the image diagonal, so weights do not depend on resolution.
//!
//! Index tensors are `Int64`; all other tensors `Float`.

use tch::{Kind, Tensor};

/// `ε` of eq. 6.
pub const EPS: f64 = 1e-8;

/// What the data, shape and slope terms are means over: counts of a stage's whole set of
/// pairs. A batch of some of the stage's views divides by these, not by its own counts,
/// and scales its items up by how rarely they are drawn, so that cycling through the
/// batches minimises the full-batch objective (an unbiased estimate of every mean).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TermCounts {
    /// Samples with a target (`α > 0`), at least 1: `n` of eq. 6.
    pub matched: f64,
    /// `avg_l` of eq. 6: the analytic drawing's mean L1 distance to the targets, image
    /// diagonals, plus `ε`.
    pub analytic_distance: f64,
    /// Triplets of the shape term, at least 1.
    pub triplets: f64,
    /// Edges of the slope term, at least 1.
    pub edges: f64,
}

/// `L_data = (1/avg_l) · (1/n) Σ α_i ‖proj(p̂_i, D_i) − q_i‖₁`, with
/// `avg_l = (1/n) Σ ‖p_i − q_i‖₁ + ε` (eq. 6): confidence-weighted L1 to the matched stroke
/// samples, normalized by how far the analytic drawing is from them. Rows with `α = 0`
/// (unmatched samples) contribute nothing. `n` and `avg_l` are the stage's
/// ([`TermCounts`]): constants, computed once on the host.
pub fn data_loss(
    deviated: &Tensor,
    target: &Tensor,
    alpha: &Tensor,
    counts: &TermCounts,
) -> Tensor {
    ((deviated - target).abs().sum_dim_intlist(1, false, Kind::Float) * alpha).sum(Kind::Float)
        / (counts.matched * counts.analytic_distance)
}

/// Consecutive-sample triplets `(j, i, k)` of the curves with what the analytic drawing
/// says about them.
pub struct Triplets {
    /// Index of each triplet's previous sample.
    pub j: Tensor,
    /// Index of each triplet's middle sample.
    pub i: Tensor,
    /// Index of each triplet's next sample.
    pub k: Tensor,
    /// Rotation `R_i` taking `p_j − p_i` to the direction of `p_k − p_i`.
    pub cos: Tensor,
    /// The rotation's sine (`cos` above).
    pub sin: Tensor,
    /// `‖p_k − p_i‖ / ‖p_j − p_i‖`.
    pub ratio: Tensor,
    /// `‖p_j − p_i‖`, to make the residual relative.
    pub length: Tensor,
    /// `1 − min(α_j, α_i, α_k) + ε` (times the batch's scale).
    pub weight: Tensor,
    /// Triplets the mean is over (the whole stage's, [`TermCounts::triplets`]).
    pub count: f64,
}

/// `L_shape` (eq. 9): the deviated edge `P_k − P_i` should be `P_j − P_i` rotated by the
/// analytic angle `R_i` and scaled by the analytic length ratio — invariant to uniform
/// scale and rotation, penalizing non-uniform scale and shear. As in the paper the residual
/// is absolute (here in image-diagonal units), averaged over the triplets.
pub fn shape_loss(deviated: &Tensor, t: &Triplets) -> Tensor {
    let (pj, pi, pk) = (
        deviated.index_select(0, &t.j),
        deviated.index_select(0, &t.i),
        deviated.index_select(0, &t.k),
    );
    let a = &pj - &pi;
    let (ax, ay) = (a.select(1, 0), a.select(1, 1));
    let rotated = Tensor::stack(&[&t.cos * &ax - &t.sin * &ay, &t.sin * &ax + &t.cos * &ay], 1)
        * t.ratio.unsqueeze(1);
    let residual = pk - pi - rotated;
    (residual.pow_tensor_scalar(2).sum_dim_intlist(1, false, Kind::Float) * &t.weight)
        .sum(Kind::Float)
        / t.count
}

/// Consecutive-sample edges `(a, b)` with the analytic edge's unit normal and length.
pub struct Edges {
    /// Index of each edge's first sample.
    pub a: Tensor,
    /// Index of each edge's second sample.
    pub b: Tensor,
    /// `[E, 2]` unit normal of the analytic edge.
    pub normal: Tensor,
    /// `[E]` length of the analytic edge, image diagonals.
    pub length: Tensor,
    /// `[E]` the batch's scale of each edge (1 in a full batch).
    pub weight: Tensor,
    /// Edges the mean is over (the whole stage's, [`TermCounts::edges`]).
    pub count: f64,
}

/// `L_slope` (eq. 10): the squared component of each deviated edge along the analytic
/// edge's normal, relative to the analytic length — slopes are kept.
pub fn slope_loss(deviated: &Tensor, e: &Edges) -> Tensor {
    let edge = deviated.index_select(0, &e.b) - deviated.index_select(0, &e.a);
    (((edge * &e.normal).sum_dim_intlist(1, false, Kind::Float) / &e.length).pow_tensor_scalar(2)
        * &e.weight)
        .sum(Kind::Float)
        / e.count
}

/// `L_S` (eq. 11) estimated on sampled pairs: `e^{−‖s_i − s_j‖²/2σ²} ‖D_i − D_j‖_F`
/// averaged over pairs, where the partner `s_j` of each anchor `s_i` is drawn near it, so
/// the estimate costs O(pairs), never O(N²).
pub fn smoothness_loss(
    d_anchor: &Tensor,
    d_partner: &Tensor,
    anchor: &Tensor,
    partner: &Tensor,
    sigma: f64,
) -> Tensor {
    let dist2 = (anchor - partner).pow_tensor_scalar(2).sum_dim_intlist(1, false, Kind::Float);
    let weight = (dist2 / (-2.0 * sigma * sigma)).exp();
    let frob = ((d_anchor - d_partner).pow_tensor_scalar(2).sum_dim_intlist(
        [1, 2].as_slice(),
        false,
        Kind::Float,
    ) + 1e-12)
        .sqrt();
    (weight * frob).mean(Kind::Float)
}

/// `L_depth` (eq. 12) on sampled pairs: the difference in (NDC) depth of two deviated
/// points should equal their analytic difference, so the deviation never flips depth order.
pub fn depth_loss(
    deviated_depth: &Tensor,
    analytic_depth: &Tensor,
    a: &Tensor,
    b: &Tensor,
) -> Tensor {
    let dev = deviated_depth.index_select(0, a) - deviated_depth.index_select(0, b);
    let ana = analytic_depth.index_select(0, a) - analytic_depth.index_select(0, b);
    (dev - ana).abs().mean(Kind::Float)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    const F: (Kind, Device) = (Kind::Float, Device::Cpu);
    const ONE: TermCounts =
        TermCounts { matched: 1.0, analytic_distance: 1.0, triplets: 1.0, edges: 1.0 };

    fn t(v: &[f32], shape: &[i64]) -> Tensor {
        Tensor::from_slice(v).view(shape)
    }

    /// A curved polyline (quarter circle) with its triplets and edges.
    fn arc() -> (Tensor, Triplets, Edges) {
        let n = 12;
        let pts: Vec<f32> = (0..n)
            .flat_map(|i| {
                let a = i as f32 / (n - 1) as f32 * 1.5;
                [0.3 * a.cos(), 0.3 * a.sin()]
            })
            .collect();
        let p = t(&pts, &[n, 2]);
        let (mut j, mut i, mut k) = (vec![], vec![], vec![]);
        for c in 1..n - 1 {
            j.push(c - 1);
            i.push(c);
            k.push(c + 1);
        }
        let (ji, ii, ki) = (Tensor::from_slice(&j), Tensor::from_slice(&i), Tensor::from_slice(&k));
        let a = p.index_select(0, &ji) - p.index_select(0, &ii);
        let b = p.index_select(0, &ki) - p.index_select(0, &ii);
        let angle = b.select(1, 1).atan2(&b.select(1, 0)) - a.select(1, 1).atan2(&a.select(1, 0));
        let la = a.pow_tensor_scalar(2).sum_dim_intlist(1, false, Kind::Float).sqrt();
        let lb = b.pow_tensor_scalar(2).sum_dim_intlist(1, false, Kind::Float).sqrt();
        let trip = Triplets {
            j: ji,
            i: ii,
            k: ki,
            cos: angle.cos(),
            sin: angle.sin(),
            ratio: &lb / &la,
            length: la,
            weight: Tensor::ones([n - 2], F),
            count: (n - 2) as f64,
        };
        let ea = Tensor::arange(n - 1, (Kind::Int64, Device::Cpu));
        let eb = &ea + 1;
        let e = p.index_select(0, &eb) - p.index_select(0, &ea);
        let len = e.pow_tensor_scalar(2).sum_dim_intlist(1, false, Kind::Float).sqrt();
        let normal = Tensor::stack(&[-e.select(1, 1), e.select(1, 0)], 1) / len.unsqueeze(1);
        let weight = Tensor::ones([n - 1], F);
        (p, trip, Edges { a: ea, b: eb, normal, length: len, weight, count: (n - 1) as f64 })
    }

    fn value(x: Tensor) -> f64 {
        x.double_value(&[])
    }

    #[test]
    fn data_loss_is_zero_on_target_and_one_at_the_analytic_drawing() {
        let analytic = t(&[0.0, 0.0, 1.0, 1.0], &[2, 2]);
        let target = t(&[0.1, 0.0, 1.0, 1.2], &[2, 2]);
        let alpha = t(&[1.0, 1.0], &[2]);
        // The analytic drawing is 0.1 and 0.2 (L1) from the targets.
        let counts = TermCounts { matched: 2.0, analytic_distance: 0.15 + EPS, ..ONE };
        assert!(value(data_loss(&target, &target, &alpha, &counts)).abs() < 1e-6);
        assert!((value(data_loss(&analytic, &target, &alpha, &counts)) - 1.0).abs() < 1e-4);
        // Unmatched rows (α = 0) are ignored entirely.
        let alpha0 = t(&[1.0, 0.0], &[2]);
        let counts0 = TermCounts { matched: 1.0, analytic_distance: 0.1 + EPS, ..ONE };
        assert!((value(data_loss(&analytic, &target, &alpha0, &counts0)) - 1.0).abs() < 1e-4);
    }

    #[test]
    fn shape_loss_ignores_similarity_transforms_and_sees_shear() {
        let (p, trip, _) = arc();
        assert!(value(shape_loss(&p, &trip)) < 1e-12, "identity");
        let (c, s) = (0.3f32.cos(), 0.3f32.sin());
        let similarity = t(&[1.7 * c, 1.7 * s, -1.7 * s, 1.7 * c], &[2, 2]);
        let moved = p.matmul(&similarity) + t(&[0.2, -0.1], &[1, 2]);
        assert!(value(shape_loss(&moved, &trip)) < 1e-11, "uniform scale + rotation + translation");
        let shear = t(&[1.0, 0.0, 0.4, 1.0], &[2, 2]);
        // A linear map keeps straight triplets straight; on this arc (0.14 rad turn per
        // 0.04-long edge) a 40% shear leaves residuals of ~2e-3, squared ~4e-6 — still
        // five orders of magnitude above what a similarity leaves.
        assert!(value(shape_loss(&p.matmul(&shear), &trip)) > 1e-7, "shear");
        let stretch = t(&[1.3, 0.0, 0.0, 1.0], &[2, 2]);
        assert!(value(shape_loss(&p.matmul(&stretch), &trip)) > 1e-7, "non-uniform scale");
    }

    #[test]
    fn slope_loss_is_zero_for_identity_and_scale_and_positive_for_rotation() {
        let (p, _, edges) = arc();
        assert!(value(slope_loss(&p, &edges)) < 1e-12);
        assert!(value(slope_loss(&(&p * 2.0), &edges)) < 1e-10, "uniform scale keeps slopes");
        let (c, s) = (0.2f32.cos(), 0.2f32.sin());
        let rotation = t(&[c, s, -s, c], &[2, 2]);
        assert!(value(slope_loss(&p.matmul(&rotation), &edges)) > 1e-3);
    }

    #[test]
    fn smoothness_loss_is_zero_for_a_constant_field_and_positive_otherwise() {
        let anchor = Tensor::rand([32, 3], F);
        let partner = &anchor + Tensor::randn([32, 3], F) * 0.05;
        let constant = (Tensor::eye(4, F) * 1.3).expand([32, 4, 4], true);
        assert!(value(smoothness_loss(&constant, &constant, &anchor, &partner, 0.1)) < 1e-5);
        let varying = Tensor::eye(4, F).unsqueeze(0)
            + anchor.sum_dim_intlist(1, false, Kind::Float).view([32, 1, 1]);
        let varying_p = Tensor::eye(4, F).unsqueeze(0)
            + partner.sum_dim_intlist(1, false, Kind::Float).view([32, 1, 1]);
        assert!(value(smoothness_loss(&varying, &varying_p, &anchor, &partner, 0.1)) > 1e-3);
    }

    #[test]
    fn depth_loss_is_zero_when_depth_differences_are_kept() {
        let depth = t(&[0.1, 0.5, 0.3, 0.9], &[4]);
        let (a, b) = (Tensor::from_slice(&[0i64, 1, 2]), Tensor::from_slice(&[3i64, 2, 0]));
        assert!(
            value(depth_loss(&(&depth + 0.2), &depth, &a, &b)) < 1e-7,
            "a shift keeps differences"
        );
        let flipped = -&depth;
        assert!(value(depth_loss(&flipped, &depth, &a, &b)) > 0.1, "an inversion is penalized");
    }
}
