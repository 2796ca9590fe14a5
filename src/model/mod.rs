//! The vehicle–track models: 15 DOF (Dumitriu §2), 20 DOF (§5, front bogie with roll) and 25 DOF
//! (both bogies with roll, [`dof25`]).
//!
//! Owns the assembly of symmetric M, C, K, the input matrix F (track irregularity under each
//! wheelset) and the selection of the measurement points, and their first-order state-space form.
//! Pure functions of the parameters: no I/O, no GPU. The derivation is in docs/model.md.

pub mod beam;
pub mod dof25;
pub mod modes;
pub mod params;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

pub use params::{Damper, DampingFactors, Direction, VehicleParams};

/// Which of the paper's two models. Written "15", "20" or "25"; read from those strings or the
/// numbers 15, 20, 25.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum ModelKind {
    /// 15 DOF: carbody bounce/pitch/bending, two bogies bounce/pitch, 4 wheelsets, 4 track masses.
    #[serde(rename = "15")]
    Dof15,
    /// 20 DOF: as 15, with roll of bogie 1 and its wheelsets and one track mass per rail under them.
    #[serde(rename = "20")]
    Dof20,
    /// 25 DOF: as 20, with the roll of bogie 2 and its wheelsets and one track mass per rail
    /// under them too (docs/model.md §9).
    #[serde(rename = "25")]
    Dof25,
}

impl<'de> Deserialize<'de> for ModelKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Label;
        impl serde::de::Visitor<'_> for Label {
            type Value = ModelKind;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("15, 20 or 25")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<ModelKind, E> {
                ModelKind::parse(s).ok_or_else(|| E::unknown_variant(s, &["15", "20", "25"]))
            }
            fn visit_i64<E: serde::de::Error>(self, n: i64) -> Result<ModelKind, E> {
                ModelKind::parse(&n.to_string())
                    .ok_or_else(|| E::invalid_value(serde::de::Unexpected::Signed(n), &self))
            }
            fn visit_u64<E: serde::de::Error>(self, n: u64) -> Result<ModelKind, E> {
                ModelKind::parse(&n.to_string())
                    .ok_or_else(|| E::invalid_value(serde::de::Unexpected::Unsigned(n), &self))
            }
        }
        d.deserialize_any(Label)
    }
}

impl ModelKind {
    /// Parses "15", "20" or "25".
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim() {
            "15" => Some(Self::Dof15),
            "20" => Some(Self::Dof20),
            "25" => Some(Self::Dof25),
            _ => None,
        }
    }
    /// Number of degrees of freedom.
    pub fn dofs(self) -> usize {
        match self {
            Self::Dof15 => 15,
            Self::Dof20 => 20,
            Self::Dof25 => 25,
        }
    }
    /// Names of the measurement points, in output order (docs/model.md §4): the front bogie's
    /// frame points and axle boxes (the paper's), then the rear bogie's frame points above
    /// wheelsets 3, 4 and its axle boxes, then the carbody above each bogie centre. The rear
    /// bogie has no roll, so its left and right points are one point each (B3, not B31 and B32).
    pub fn point_names(self) -> &'static [&'static str] {
        match self {
            Self::Dof15 => &[
                "B1", "B2", "Bw1", "Bw2", "B3", "B4", "Bw3", "Bw4", "C1", "C2",
            ],
            Self::Dof20 => &[
                "B11", "B21", "Bw11", "Bw21", "B12", "B22", "Bw12", "Bw22", "B3", "B4", "Bw3",
                "Bw4", "C1", "C2",
            ],
            Self::Dof25 => dof25::POINT_NAMES,
        }
    }

    /// The points that are mirror images of each other in the vehicle's longitudinal plane of
    /// symmetry, as (left, right) output indices: the front bogie's left and right frame points
    /// and axle boxes of the 20-DOF model (B11/B12, B21/B22, Bw11/Bw12, Bw21/Bw22); none on the
    /// 15-DOF model, which has no roll. The GPU engine accumulates the window covariance of
    /// their half-sums and half-differences, so a left-minus-right feature keeps its digits in
    /// f32 (docs/engines.md).
    pub fn mirror_pairs(self) -> &'static [(usize, usize)] {
        match self {
            Self::Dof15 => &[],
            Self::Dof20 => &[(0, 4), (1, 5), (2, 6), (3, 7)],
            Self::Dof25 => &[
                (0, 4),
                (1, 5),
                (2, 6),
                (3, 7),
                (8, 12),
                (9, 13),
                (10, 14),
                (11, 15),
            ],
        }
    }

    /// How many of [`Self::point_names`] the paper's output set had (the front bogie's points):
    /// the later ones were appended, so every earlier column keeps its index.
    pub fn front_bogie_points(self) -> usize {
        match self {
            Self::Dof15 => 4,
            Self::Dof20 | Self::Dof25 => 8,
        }
    }
    /// Names of the generalised coordinates, in DOF order.
    pub fn dof_names(self) -> &'static [&'static str] {
        match self {
            Self::Dof15 => &[
                "zc", "thc", "Tc", "zb1", "thb1", "zb2", "thb2", "zw1", "zw2", "zw3", "zw4", "zr1",
                "zr2", "zr3", "zr4",
            ],
            Self::Dof20 => &[
                "zc", "thc", "Tc", "zb1", "thb1", "phb1", "zb2", "thb2", "zw1", "phw1", "zw2",
                "phw2", "zw3", "zw4", "zr11", "zr12", "zr21", "zr22", "zr3", "zr4",
            ],
            Self::Dof25 => dof25::DOF_NAMES,
        }
    }
    /// The inputs this model takes on a track whose inputs are `track` (the scenario's): the
    /// 25-DOF model takes the cross-level under all four wheelsets where the rails differ.
    pub fn inputs_for(self, track: Inputs) -> Inputs {
        match (self, track) {
            (Self::Dof25, Inputs::PerWheel) => Inputs::BothBogies,
            (_, t) => t,
        }
    }
    /// Label such as "15".
    pub fn label(self) -> &'static str {
        match self {
            Self::Dof15 => "15",
            Self::Dof20 => "20",
            Self::Dof25 => "25",
        }
    }
}

/// Number of centreline track inputs: the vertical level under each of the four wheelsets.
pub const N_INPUTS: usize = 4;

/// What the track inputs of a model are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Inputs {
    /// The centreline level η_j under wheelsets 1–4 (identical rails: the paper's model).
    Centreline,
    /// [η_1..η_4, h_1, h_2]: the centreline level under each wheelset and the cross-level
    /// h under the two wheelsets of the roll-capable front bogie, whose wheel k sees
    /// η_j + s_k h_j (s = −1 for wheel 1, +1 for wheel 2). The 15-DOF model and the rear bogie
    /// have no roll and see the centreline only.
    PerWheel,
    /// [η_1..η_4, h_1..h_4]: the centreline level and the cross-level under every wheelset
    /// (the 25-DOF model, whose two bogies roll, on a track whose rails differ).
    BothBogies,
}

impl Inputs {
    /// Number of inputs m (the discrete input w = [u; u̇] has 2m entries).
    pub fn count(self) -> usize {
        match self {
            Inputs::Centreline => N_INPUTS,
            Inputs::PerWheel => N_INPUTS + 2,
            Inputs::BothBogies => 2 * N_INPUTS,
        }
    }
    /// The inputs of a system with `m` inputs (4, 6 or 8), if it is one of these.
    pub fn from_count(m: usize) -> Option<Inputs> {
        [Inputs::Centreline, Inputs::PerWheel, Inputs::BothBogies]
            .into_iter()
            .find(|i| i.count() == m)
    }
    /// Which process and wheelset each input is: (cross-level?, wheelset index 0..4).
    pub fn channels(self) -> &'static [(bool, usize)] {
        match self {
            Inputs::Centreline => &[(false, 0), (false, 1), (false, 2), (false, 3)],
            Inputs::PerWheel => &[
                (false, 0),
                (false, 1),
                (false, 2),
                (false, 3),
                (true, 0),
                (true, 1),
            ],
            Inputs::BothBogies => &[
                (false, 0),
                (false, 1),
                (false, 2),
                (false, 3),
                (true, 0),
                (true, 1),
                (true, 2),
                (true, 3),
            ],
        }
    }
}

/// Second-order model M q̈ + C q̇ + K q = F η, with measurement accelerations y = S q̈.
#[derive(Debug, Clone)]
pub struct Model {
    pub kind: ModelKind,
    /// Mass matrix, diagonal (kg, kg m²).
    pub m: DMatrix<f64>,
    /// Damping matrix.
    pub c: DMatrix<f64>,
    /// Stiffness matrix.
    pub k: DMatrix<f64>,
    /// Input matrix: column j is the generalised force per metre of input j ([`Inputs`]).
    pub f: DMatrix<f64>,
    /// What the columns of `f` are.
    pub inputs: Inputs,
    /// Point selection: row p gives the vertical displacement of measurement point p.
    pub s: DMatrix<f64>,
}

/// First-order form ẋ = A x + B η, y = C x + D η with x = [q; q̇].
#[derive(Debug, Clone)]
pub struct StateSpace {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
    /// Output pairs that mirror each other ([`ModelKind::mirror_pairs`]).
    pub mirror: Vec<(usize, usize)>,
}

impl StateSpace {
    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.a.nrows()
    }
    /// Number of outputs.
    pub fn n_outputs(&self) -> usize {
        self.c.nrows()
    }
}

/// A two-node spring or damper: relative deflection δ = Σ g_i q_i (minus η for a contact).
struct Assembler {
    n: usize,
    m: DMatrix<f64>,
    c: DMatrix<f64>,
    k: DMatrix<f64>,
    f: DMatrix<f64>,
}

impl Assembler {
    fn new(n: usize, inputs: Inputs) -> Self {
        Self {
            n,
            m: DMatrix::zeros(n, n),
            c: DMatrix::zeros(n, n),
            k: DMatrix::zeros(n, n),
            f: DMatrix::zeros(n, inputs.count()),
        }
    }
    fn mass(&mut self, i: usize, value: f64) {
        self.m[(i, i)] += value;
    }
    fn outer(mat: &mut DMatrix<f64>, g: &[(usize, f64)], value: f64) {
        for &(i, gi) in g {
            for &(j, gj) in g {
                mat[(i, j)] += value * gi * gj;
            }
        }
    }
    /// Kelvin–Voigt element between the points δ = gᵀq.
    fn kelvin(&mut self, g: &[(usize, f64)], stiffness: f64, damping: f64) {
        Self::outer(&mut self.k, g, stiffness);
        Self::outer(&mut self.c, g, damping);
    }
    /// Contact spring δ = gᵀq − Σ_i w_i u_i over inputs (i, w_i): potential ½k(gᵀq − wᵀu)² gives
    /// F[:, i] += k w_i g.
    fn contact(&mut self, g: &[(usize, f64)], inputs: &[(usize, f64)], stiffness: f64) {
        Self::outer(&mut self.k, g, stiffness);
        for &(u, wu) in inputs {
            for &(i, gi) in g {
                self.f[(i, u)] += stiffness * wu * gi;
            }
        }
    }
    fn finish(self, kind: ModelKind, inputs: Inputs, s: DMatrix<f64>) -> Model {
        debug_assert_eq!(self.n, kind.dofs());
        Model {
            kind,
            m: self.m,
            c: self.c,
            k: self.k,
            f: self.f,
            inputs,
            s,
        }
    }
}

/// Assembles the chosen model with centreline inputs (identical rails). `damping` scales c_b of
/// the four dampers of bogie 1; the 15-DOF model has one damper pair per wheelset and accepts
/// only equal factors per wheelset (use the 20-DOF model for asymmetric faults): it uses the
/// mean of c11, c12 (and of c21, c22).
pub fn assemble(kind: ModelKind, p: &VehicleParams, damping: &DampingFactors) -> Model {
    assemble_with(kind, p, damping, Inputs::Centreline)
}

/// Assembles the chosen model with the given inputs; the 15-DOF model has no roll and always
/// takes [`Inputs::Centreline`].
pub fn assemble_with(
    kind: ModelKind,
    p: &VehicleParams,
    damping: &DampingFactors,
    inputs: Inputs,
) -> Model {
    assemble_vehicle(kind, p, damping, 1.0, inputs)
}

/// As [`assemble_with`], with the rear bogie's primary dampers at `rear_factor` × c_b (a
/// vehicle of a fleet has its own).
pub fn assemble_vehicle(
    kind: ModelKind,
    p: &VehicleParams,
    damping: &DampingFactors,
    rear_factor: f64,
    inputs: Inputs,
) -> Model {
    match kind {
        ModelKind::Dof15 => assemble15(p, damping, rear_factor),
        ModelKind::Dof20 => assemble20(p, damping, rear_factor, inputs),
        ModelKind::Dof25 => dof25::assemble25(p, damping, rear_factor, inputs),
    }
}

/// Carbody (zc, θc, Tc at DOFs 0–2), secondary suspensions to the bogie bounce DOFs `zb`;
/// `roll` is the front bogie's roll DOF where it has one (its secondary then sits at ±b_s).
fn carbody(a: &mut Assembler, p: &VehicleParams, zb: [usize; 2], roll: Option<usize>) {
    let (ac, eps) = (p.ac_m(), p.epsilon());
    a.mass(0, p.carbody_mass);
    a.mass(1, p.carbody_pitch_inertia);
    a.mass(2, p.bending_modal_mass);
    a.k[(2, 2)] += p.bending_modal_stiffness;
    a.c[(2, 2)] += p.bending_modal_damping;
    // Bogie 1 under the carbody point at +a_c, bogie 2 at −a_c.
    for (i, &zbi) in zb.iter().enumerate() {
        let x = if i == 0 { ac } else { -ac };
        let g = [(zbi, 1.0), (0, -1.0), (1, -x), (2, -eps)];
        // Springs (k_c each) at ±b_s and dampers (c_c each) at ±b_d against a carbody that
        // does not roll; a zero base is one element of 2k_c or 2c_c on the centre line.
        let rolls = roll.filter(|_| i == 0);
        for (half_base, k, c) in [
            (p.bs_m(), p.secondary_stiffness, 0.0),
            (p.bd_m(), 0.0, p.secondary_damping),
        ] {
            match rolls {
                Some(ph) if half_base > 0.0 => {
                    for s in 0..2 {
                        let mut gs = g.to_vec();
                        gs.push((ph, side(s, half_base)));
                        a.kelvin(&gs, 0.5 * k, 0.5 * c);
                    }
                }
                _ => a.kelvin(&g, k, c),
            }
        }
    }
}

/// One bogie of the 15-DOF kind (bounce `zb`, pitch `th`), its two wheelsets and their track
/// masses, wheelset j under bogie position ±a_b. `factors` scale 2c_b per wheelset.
#[allow(clippy::too_many_arguments)]
fn planar_bogie(
    a: &mut Assembler,
    p: &VehicleParams,
    zb: usize,
    th: usize,
    zw: [usize; 2],
    zr: [usize; 2],
    inputs: [usize; 2],
    factors: [f64; 2],
) {
    let ab = p.ab_m();
    a.mass(zb, p.bogie_mass);
    a.mass(th, p.bogie_pitch_inertia);
    for w in 0..2 {
        let x = if w == 0 { ab } else { -ab };
        a.mass(zw[w], p.wheelset_mass);
        a.mass(zr[w], p.track_mass);
        a.kelvin(
            &[(zb, 1.0), (th, x), (zw[w], -1.0)],
            2.0 * p.primary_stiffness,
            2.0 * p.primary_damping * factors[w],
        );
        a.contact(
            &[(zw[w], 1.0), (zr[w], -1.0)],
            &[(inputs[w], 1.0)],
            2.0 * p.contact_stiffness,
        );
        a.kelvin(
            &[(zr[w], 1.0)],
            2.0 * p.track_stiffness,
            2.0 * p.track_damping,
        );
    }
}

fn assemble15(p: &VehicleParams, d: &DampingFactors, rear: f64) -> Model {
    let mut a = Assembler::new(15, Inputs::Centreline);
    carbody(&mut a, p, [3, 5], None);
    let f1 = 0.5 * (d.c11 + d.c12);
    let f2 = 0.5 * (d.c21 + d.c22);
    planar_bogie(&mut a, p, 3, 4, [7, 8], [11, 12], [0, 1], [f1, f2]);
    planar_bogie(&mut a, p, 5, 6, [9, 10], [13, 14], [2, 3], [rear, rear]);
    let ab = p.ab_m();
    let mut s = DMatrix::zeros(10, 15);
    s[(0, 3)] = 1.0; // B1 = zb1 + a_b θb1
    s[(0, 4)] = ab;
    s[(1, 3)] = 1.0; // B2 = zb1 − a_b θb1
    s[(1, 4)] = -ab;
    s[(2, 7)] = 1.0; // Bw1 = zw1
    s[(3, 8)] = 1.0; // Bw2 = zw2
    rear_and_carbody_points(&mut s, 4, p, (5, 6), (9, 10));
    a.finish(ModelKind::Dof15, Inputs::Centreline, s)
}

/// The points after the front bogie's, from row `first`: B3, B4 (rear frame above wheelsets
/// 3, 4: z_b2 ± a_b θ_b2), Bw3, Bw4 (their axle boxes), C1, C2 (carbody above each bogie centre:
/// z_c ± a_c θ_c + ε T_c). `rear` is (z_b2, θ_b2), `wheels` (z_w3, z_w4); the carbody is DOFs 0–2.
fn rear_and_carbody_points(
    s: &mut DMatrix<f64>,
    first: usize,
    p: &VehicleParams,
    rear: (usize, usize),
    wheels: (usize, usize),
) {
    let (ab, ac, eps) = (p.ab_m(), p.ac_m(), p.epsilon());
    for (i, x) in [ab, -ab].into_iter().enumerate() {
        s[(first + i, rear.0)] = 1.0;
        s[(first + i, rear.1)] = x;
    }
    s[(first + 2, wheels.0)] = 1.0;
    s[(first + 3, wheels.1)] = 1.0;
    for (i, x) in [ac, -ac].into_iter().enumerate() {
        s[(first + 4 + i, 0)] = 1.0;
        s[(first + 4 + i, 1)] = x;
        s[(first + 4 + i, 2)] = eps;
    }
}

/// Lateral coordinate of side k (0 = wheel "1", 1 = wheel "2") at half-base `half`.
fn side(k: usize, half: f64) -> f64 {
    if k == 0 {
        -half
    } else {
        half
    }
}

fn assemble20(p: &VehicleParams, d: &DampingFactors, rear: f64, inputs: Inputs) -> Model {
    // DOFs: 0 zc, 1 θc, 2 Tc, 3 zb1, 4 θb1, 5 φb1, 6 zb2, 7 θb2, 8 zw1, 9 φw1, 10 zw2, 11 φw2,
    // 12 zw3, 13 zw4, 14 zr11, 15 zr12, 16 zr21, 17 zr22, 18 zr3, 19 zr4.
    let mut a = Assembler::new(20, inputs);
    carbody(&mut a, p, [3, 6], Some(5));
    planar_bogie(&mut a, p, 6, 7, [12, 13], [18, 19], [2, 3], [rear, rear]);
    let (ab, b, e) = (p.ab_m(), p.b_m(), p.e_m());
    let (zb, th, ph) = (3, 4, 5);
    a.mass(zb, p.bogie_mass);
    a.mass(th, p.bogie_pitch_inertia);
    a.mass(ph, p.bogie_roll_inertia);
    let factors = [[d.c11, d.c12], [d.c21, d.c22]];
    let wheel = [(8, 9), (10, 11)];
    let rails = [[14, 15], [16, 17]];
    for w in 0..2 {
        let x = if w == 0 { ab } else { -ab };
        let (zw, phw) = wheel[w];
        a.mass(zw, p.wheelset_mass);
        a.mass(phw, p.wheelset_roll_inertia);
        for k in 0..2 {
            let (yb, ye) = (side(k, b), side(k, e));
            // Primary suspension between the frame and the axle box, both at lateral ±b.
            a.kelvin(
                &[(zb, 1.0), (th, x), (ph, yb), (zw, -1.0), (phw, -yb)],
                p.primary_stiffness,
                p.primary_damping * factors[w][k],
            );
            let zr = rails[w][k];
            a.mass(zr, 0.5 * p.track_mass);
            // Rail jk carries η_j + s_k h_j.
            let rail: &[(usize, f64)] = match inputs {
                Inputs::Centreline => &[(w, 1.0)],
                _ => &[(w, 1.0), (N_INPUTS + w, side(k, 1.0))],
            };
            a.contact(
                &[(zw, 1.0), (phw, ye), (zr, -1.0)],
                rail,
                p.contact_stiffness,
            );
            a.kelvin(&[(zr, 1.0)], p.track_stiffness, p.track_damping);
        }
    }
    let mut s = DMatrix::zeros(14, 20);
    // B11 B21 Bw11 Bw21 B12 B22 Bw12 Bw22: frame points above wheel jk, axle boxes of wheel jk.
    for k in 0..2 {
        let yb = side(k, b);
        for w in 0..2 {
            let x = if w == 0 { ab } else { -ab };
            let frame_row = 4 * k + w;
            s[(frame_row, zb)] = 1.0;
            s[(frame_row, th)] = x;
            s[(frame_row, ph)] = yb;
            let (zw, phw) = wheel[w];
            let box_row = 4 * k + 2 + w;
            s[(box_row, zw)] = 1.0;
            s[(box_row, phw)] = yb;
        }
    }
    rear_and_carbody_points(&mut s, 8, p, (6, 7), (12, 13));
    a.finish(ModelKind::Dof20, inputs, s)
}

impl Model {
    /// Number of degrees of freedom.
    pub fn n_dofs(&self) -> usize {
        self.m.nrows()
    }

    /// The first-order form with x = [q; q̇]. Outputs are accelerations y = S M⁻¹(F η − K q − C q̇).
    pub fn state_space(&self) -> StateSpace {
        let n = self.n_dofs();
        let minv = DMatrix::from_diagonal(&self.m.diagonal().map(|v| 1.0 / v));
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        a.view_mut((0, n), (n, n)).fill_with_identity();
        a.view_mut((n, 0), (n, n)).copy_from(&(-&minv * &self.k));
        a.view_mut((n, n), (n, n)).copy_from(&(-&minv * &self.c));
        let m = self.f.ncols();
        let mut b = DMatrix::zeros(2 * n, m);
        b.view_mut((n, 0), (n, m)).copy_from(&(&minv * &self.f));
        let sa = &self.s * a.view((n, 0), (n, 2 * n));
        let d = &self.s * &minv * &self.f;
        StateSpace {
            a,
            b,
            c: sa,
            d,
            mirror: self.kind.mirror_pairs().to_vec(),
        }
    }
}

#[cfg(test)]
mod tests;
