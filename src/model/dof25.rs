//! The 25-DOF model: the 20-DOF model with the rear bogie's roll φ_b2, the roll of wheelsets 3
//! and 4 and the rear track split per rail like the front, so every primary damper c11…c42 can
//! differ and the nominal coach is symmetric front to rear (docs/model.md §9).
//!
//! DOFs: 0 z_c, 1 θ_c, 2 T_c, 3 z_b1, 4 θ_b1, 5 φ_b1, 6 z_b2, 7 θ_b2, 8 φ_b2, 9 z_w1, 10 φ_w1,
//! 11 z_w2, 12 φ_w2, 13 z_w3, 14 φ_w3, 15 z_w4, 16 φ_w4, 17 z_r11, 18 z_r12, 19 z_r21,
//! 20 z_r22, 21 z_r31, 22 z_r32, 23 z_r41, 24 z_r42.

use nalgebra::DMatrix;

use super::{side, Assembler, DampingFactors, Inputs, Model, ModelKind, VehicleParams, N_INPUTS};

/// Names of the generalised coordinates, in DOF order.
pub const DOF_NAMES: &[&str] = &[
    "zc", "thc", "Tc", "zb1", "thb1", "phb1", "zb2", "thb2", "phb2", "zw1", "phw1", "zw2", "phw2",
    "zw3", "phw3", "zw4", "phw4", "zr11", "zr12", "zr21", "zr22", "zr31", "zr32", "zr41", "zr42",
];

/// The 18 measurement points in output order: the front bogie's eight in the 20-DOF model's
/// order (so its columns keep their indices), the rear bogie's eight in the same pattern, then
/// the carbody above each bogie centre.
pub const POINT_NAMES: &[&str] = &[
    "B11", "B21", "Bw11", "Bw21", "B12", "B22", "Bw12", "Bw22", "B31", "B41", "Bw31", "Bw41",
    "B32", "B42", "Bw32", "Bw42", "C1", "C2",
];

/// DOF indices of one rolling bogie: frame (z, θ, φ), its two wheelsets' (z, φ) and the rails
/// under them, `rails[w][k]`.
struct Bogie {
    zb: usize,
    th: usize,
    ph: usize,
    wheels: [(usize, usize); 2],
    rails: [[usize; 2]; 2],
}

const BOGIES: [Bogie; 2] = [
    Bogie {
        zb: 3,
        th: 4,
        ph: 5,
        wheels: [(9, 10), (11, 12)],
        rails: [[17, 18], [19, 20]],
    },
    Bogie {
        zb: 6,
        th: 7,
        ph: 8,
        wheels: [(13, 14), (15, 16)],
        rails: [[21, 22], [23, 24]],
    },
];

/// Assembles the 25-DOF model. `damping` holds all eight factors; the rear bogie's are further
/// scaled by `rear_factor` (a fleet vehicle's own rear damping). Inputs: [`Inputs::Centreline`]
/// as given, anything with a cross-level becomes [`Inputs::BothBogies`] (the cross-level under
/// all four wheelsets).
pub fn assemble25(
    p: &VehicleParams,
    d: &DampingFactors,
    rear_factor: f64,
    inputs: Inputs,
) -> Model {
    let inputs = ModelKind::Dof25.inputs_for(inputs);
    let mut a = Assembler::new(25, inputs);
    carbody(&mut a, p);
    let f = d.all();
    let factors = [
        [[f[0], f[1]], [f[2], f[3]]],
        [
            [f[4] * rear_factor, f[5] * rear_factor],
            [f[6] * rear_factor, f[7] * rear_factor],
        ],
    ];
    for (i, bogie) in BOGIES.iter().enumerate() {
        rolling_bogie(&mut a, p, bogie, 2 * i, factors[i], inputs);
    }
    let mut s = DMatrix::zeros(POINT_NAMES.len(), 25);
    let (ab, ac, b, eps) = (p.ab_m(), p.ac_m(), p.b_m(), p.epsilon());
    // Per bogie i, rows 8i + 4k + w: the frame above wheel (2i + w + 1, k + 1), then its axle box.
    for (i, bogie) in BOGIES.iter().enumerate() {
        for k in 0..2 {
            let yb = side(k, b);
            for w in 0..2 {
                let x = if w == 0 { ab } else { -ab };
                let frame_row = 8 * i + 4 * k + w;
                s[(frame_row, bogie.zb)] = 1.0;
                s[(frame_row, bogie.th)] = x;
                s[(frame_row, bogie.ph)] = yb;
                let (zw, phw) = bogie.wheels[w];
                let box_row = 8 * i + 4 * k + 2 + w;
                s[(box_row, zw)] = 1.0;
                s[(box_row, phw)] = yb;
            }
        }
    }
    for (i, x) in [ac, -ac].into_iter().enumerate() {
        s[(16 + i, 0)] = 1.0;
        s[(16 + i, 1)] = x;
        s[(16 + i, 2)] = eps;
    }
    a.finish(ModelKind::Dof25, inputs, s)
}

/// The carbody (DOFs 0–2) and both secondaries: springs (k_c each) at ±b_s and dampers (c_c
/// each) at ±b_d against a carbody that does not roll, on each bogie's roll; a zero base is one
/// element of 2k_c or 2c_c on the centre line (the paper's).
fn carbody(a: &mut Assembler, p: &VehicleParams) {
    let (ac, eps) = (p.ac_m(), p.epsilon());
    a.mass(0, p.carbody_mass);
    a.mass(1, p.carbody_pitch_inertia);
    a.mass(2, p.bending_modal_mass);
    a.k[(2, 2)] += p.bending_modal_stiffness;
    a.c[(2, 2)] += p.bending_modal_damping;
    for (i, bogie) in BOGIES.iter().enumerate() {
        let x = if i == 0 { ac } else { -ac };
        let g = [(bogie.zb, 1.0), (0, -1.0), (1, -x), (2, -eps)];
        for (half_base, k, c) in [
            (p.bs_m(), p.secondary_stiffness, 0.0),
            (p.bd_m(), 0.0, p.secondary_damping),
        ] {
            if half_base > 0.0 {
                for s in 0..2 {
                    let mut gs = g.to_vec();
                    gs.push((bogie.ph, side(s, half_base)));
                    a.kelvin(&gs, 0.5 * k, 0.5 * c);
                }
            } else {
                a.kelvin(&g, k, c);
            }
        }
    }
}

/// One rolling bogie, its two wheelsets (global indices `first`, `first + 1`: wheelset
/// `first` under +a_b) and their four rails; `factors[w][k]` scale c_b of wheel (w, k).
fn rolling_bogie(
    a: &mut Assembler,
    p: &VehicleParams,
    bogie: &Bogie,
    first: usize,
    factors: [[f64; 2]; 2],
    inputs: Inputs,
) {
    let (ab, b, e) = (p.ab_m(), p.b_m(), p.e_m());
    let (zb, th, ph) = (bogie.zb, bogie.th, bogie.ph);
    a.mass(zb, p.bogie_mass);
    a.mass(th, p.bogie_pitch_inertia);
    a.mass(ph, p.bogie_roll_inertia);
    for w in 0..2 {
        let x = if w == 0 { ab } else { -ab };
        let (zw, phw) = bogie.wheels[w];
        let j = first + w;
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
            let zr = bogie.rails[w][k];
            a.mass(zr, 0.5 * p.track_mass);
            // Rail jk carries η_j + s_k h_j.
            let rail: &[(usize, f64)] = match inputs {
                Inputs::Centreline => &[(j, 1.0)],
                _ => &[(j, 1.0), (N_INPUTS + j, side(k, 1.0))],
            };
            a.contact(
                &[(zw, 1.0), (phw, ye), (zr, -1.0)],
                rail,
                p.contact_stiffness,
            );
            a.kelvin(&[(zr, 1.0)], p.track_stiffness, p.track_damping);
        }
    }
}
