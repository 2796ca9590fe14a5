//! Vehicle–track parameters: the paper's Table 1, with the symbols it uses.
//!
//! Owns the numbers only; assembly lives in [`super::assemble`]. Every Table 1 value appears
//! here once, in [`VehicleParams::default`].

use serde::{Deserialize, Serialize};

/// Physical parameters of the coach and the track (SI units throughout).
///
/// Field names follow the scenario keys of the `[vehicle]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// m_c, carbody mass (kg).
    pub carbody_mass: f64,
    /// m_b, bogie frame mass (kg).
    pub bogie_mass: f64,
    /// m_w, wheelset mass (kg).
    pub wheelset_mass: f64,
    /// m_r, equivalent track mass per wheelset (kg; split into two rails of m_r/2 in the 20-DOF
    /// model).
    pub track_mass: f64,
    /// L_c, carbody length (m).
    pub carbody_length: f64,
    /// 2a_c, carbody wheelbase, the bogie pivot distance (m).
    pub carbody_wheelbase: f64,
    /// 2a_b, bogie wheelbase (m).
    pub bogie_wheelbase: f64,
    /// J_cθ, carbody pitch inertia (kg m²). The paper prints 1.840×10³, a typo for 1.84×10⁶.
    pub carbody_pitch_inertia: f64,
    /// J_bθ, bogie pitch inertia (kg m²).
    pub bogie_pitch_inertia: f64,
    /// J_bφ, bogie roll inertia (kg m²); not in the paper (see docs/model.md).
    pub bogie_roll_inertia: f64,
    /// J_wφ, wheelset roll inertia (kg m²); not in the paper (see docs/model.md).
    pub wheelset_roll_inertia: f64,
    /// m_mc, carbody modal mass of the first vertical bending mode (kg).
    pub bending_modal_mass: f64,
    /// c_mc, carbody modal damping (N s/m).
    pub bending_modal_damping: f64,
    /// k_mc, carbody modal stiffness (N/m).
    pub bending_modal_stiffness: f64,
    /// 2k_c, secondary suspension stiffness per bogie (N/m).
    pub secondary_stiffness: f64,
    /// 2c_c, secondary suspension damping per bogie (N s/m).
    pub secondary_damping: f64,
    /// k_b, primary suspension stiffness per wheel (N/m).
    pub primary_stiffness: f64,
    /// c_b, primary suspension damping per wheel (N s/m; the reference damping constant).
    pub primary_damping: f64,
    /// k_r, track stiffness per rail (N/m; 2k_r per wheelset).
    pub track_stiffness: f64,
    /// c_r, track damping per rail (N s/m; 2c_r per wheelset).
    pub track_damping: f64,
    /// k_H, linearised wheel–rail contact stiffness per wheel (N/m; 2k_H per wheelset).
    pub contact_stiffness: f64,
    /// 2b, lateral base of the primary suspension, at the axle boxes (m).
    pub suspension_lateral_base: f64,
    /// 2e, lateral distance of the wheel–rail contact points (m).
    pub contact_lateral_base: f64,
    /// 2b_s, lateral base of the front bogie's secondary springs (m); 0 = the paper's single
    /// secondary spring on the centre line (no roll stiffness on the bogie frame). 20-DOF model
    /// only: the rear bogie and the 15-DOF model have no roll.
    pub secondary_lateral_base: f64,
    /// 2b_d, lateral base of the front bogie's vertical secondary dampers (m), apart from the
    /// springs': 0 = one damper on the centre line (no roll damping on the bogie frame).
    pub secondary_damper_lateral_base: f64,
    /// D, wheel diameter on the tread (m; 2R, R the rolling radius): sets the frequency V/R of a
    /// wheel eccentricity (docs/model.md §10). Not in the paper: a new 920 mm wheel, the
    /// standard diameter of coach wheelsets. Left out of a written scenario at its default, so
    /// a scenario without it writes its scenario.toml as before.
    #[serde(skip_serializing_if = "is_standard_wheel")]
    pub wheel_diameter_m: f64,
}

/// The default wheel diameter (m).
pub const WHEEL_DIAMETER_M: f64 = 0.92;

fn is_standard_wheel(d: &f64) -> bool {
    *d == WHEEL_DIAMETER_M
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            carbody_mass: 41_000.0,
            bogie_mass: 2_700.0,
            wheelset_mass: 1_400.0,
            track_mass: 175.0,
            carbody_length: 24.5,
            carbody_wheelbase: 17.2,
            bogie_wheelbase: 2.5,
            carbody_pitch_inertia: 1.84e6,
            bogie_pitch_inertia: 1_728.0,
            bogie_roll_inertia: 1_700.0,
            wheelset_roll_inertia: 900.0,
            bending_modal_mass: 42_477.0,
            bending_modal_damping: 64_053.0,
            bending_modal_stiffness: 107.32e6,
            secondary_stiffness: 1.14e6,
            secondary_damping: 81.8e3,
            primary_stiffness: 0.616e6,
            primary_damping: 9.05e3,
            track_stiffness: 70e6,
            track_damping: 60e3,
            contact_stiffness: 1_500e6,
            suspension_lateral_base: 2.0,
            contact_lateral_base: 1.5,
            secondary_lateral_base: 0.0,
            secondary_damper_lateral_base: 0.0,
            wheel_diameter_m: WHEEL_DIAMETER_M,
        }
    }
}

impl VehicleParams {
    /// a_c, half the carbody wheelbase (m).
    pub fn ac_m(&self) -> f64 {
        0.5 * self.carbody_wheelbase
    }
    /// a_b, half the bogie wheelbase (m).
    pub fn ab_m(&self) -> f64 {
        0.5 * self.bogie_wheelbase
    }
    /// b, half the lateral base of the primary suspension (m).
    pub fn b_m(&self) -> f64 {
        0.5 * self.suspension_lateral_base
    }
    /// b_s, half the lateral base of the secondary springs (m).
    pub fn bs_m(&self) -> f64 {
        0.5 * self.secondary_lateral_base
    }
    /// b_d, half the lateral base of the secondary dampers (m).
    pub fn bd_m(&self) -> f64 {
        0.5 * self.secondary_damper_lateral_base
    }
    /// e, half the lateral distance of the contact points (m).
    pub fn e_m(&self) -> f64 {
        0.5 * self.contact_lateral_base
    }
    /// Distances behind the leading wheelset at which wheelsets 1–4 meet the same irregularity (m).
    pub fn wheelset_delays_m(&self) -> [f64; 4] {
        let (wb, wc) = (self.bogie_wheelbase, self.carbody_wheelbase);
        [0.0, wb, wc, wc + wb]
    }

    /// The distances of [`Self::wheelset_delays_m`] for a coach running `direction`: in
    /// reverse wheelset 4 leads, so wheelset j meets the irregularity d_4 − d_j behind it.
    pub fn delays_m(&self, direction: Direction) -> [f64; 4] {
        let d = self.wheelset_delays_m();
        match direction {
            Direction::Forward => d,
            Direction::Reverse => std::array::from_fn(|j| d[3] - d[j]),
        }
    }

    /// ε = X_c(l_1): the bending eigenfunction at the secondary-suspension points.
    pub fn epsilon(&self) -> f64 {
        super::beam::epsilon(self.carbody_length, self.ac_m())
    }
}

/// Which end of the coach leads: forward, wheelset 1 (the paper's); reverse, wheelset 4. The
/// coach keeps its own coordinates (wheelset j, side k on the same rail): only the order in
/// which the wheelsets meet the track changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    #[default]
    Forward,
    Reverse,
}

impl Direction {
    /// "forward" or "reverse".
    pub fn label(self) -> &'static str {
        match self {
            Direction::Forward => "forward",
            Direction::Reverse => "reverse",
        }
    }
    /// Whether this is [`Direction::Forward`] (for `skip_serializing_if`).
    pub fn is_forward(&self) -> bool {
        *self == Direction::Forward
    }
}

/// Damping factors of the primary dampers, as fractions of c_b.
///
/// Wheel jk is wheel k (1 = left, 2 = right, see docs/model.md) of wheelset j (1, 2 under the
/// front bogie, 3, 4 under the rear one). The rear bogie's dampers c31…c42 can differ only in the
/// 25-DOF model (the others have one rear factor per vehicle); they are written out only where
/// they differ from 1, so a scenario without them reads and writes as before.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DampingFactors {
    pub c11: f64,
    pub c12: f64,
    pub c21: f64,
    pub c22: f64,
    #[serde(skip_serializing_if = "is_one")]
    pub c31: f64,
    #[serde(skip_serializing_if = "is_one")]
    pub c32: f64,
    #[serde(skip_serializing_if = "is_one")]
    pub c41: f64,
    #[serde(skip_serializing_if = "is_one")]
    pub c42: f64,
}

fn is_one(v: &f64) -> bool {
    *v == 1.0
}

impl Default for DampingFactors {
    fn default() -> Self {
        Self::HEALTHY
    }
}

impl DampingFactors {
    /// All dampers at their reference value c_b.
    pub const HEALTHY: Self = Self {
        c11: 1.0,
        c12: 1.0,
        c21: 1.0,
        c22: 1.0,
        c31: 1.0,
        c32: 1.0,
        c41: 1.0,
        c42: 1.0,
    };
    /// Damper names in the order of [`Self::as_array`] (the names of [`Damper::ALL`]).
    pub const NAMES: [&'static str; 4] = ["c11", "c12", "c21", "c22"];
    /// Every primary damper's name, in the order of [`Self::all`]: the front bogie's, then the
    /// rear bogie's (`c31`, `c32`, `c41`, `c42`).
    pub const ALL_NAMES: [&'static str; 8] =
        ["c11", "c12", "c21", "c22", "c31", "c32", "c41", "c42"];

    /// Every factor, `[c11, c12, c21, c22, c31, c32, c41, c42]`.
    pub fn all(&self) -> [f64; 8] {
        [
            self.c11, self.c12, self.c21, self.c22, self.c31, self.c32, self.c41, self.c42,
        ]
    }
    /// The rear bogie's factors `[c31, c32, c41, c42]`.
    pub fn rear(&self) -> [f64; 4] {
        [self.c31, self.c32, self.c41, self.c42]
    }
    /// Builds the factors from [`Self::all`]'s order.
    pub fn from_all(a: [f64; 8]) -> Self {
        Self {
            c11: a[0],
            c12: a[1],
            c21: a[2],
            c22: a[3],
            c31: a[4],
            c32: a[5],
            c41: a[6],
            c42: a[7],
        }
    }
    /// Index (0..8) in [`Self::all`] of any primary damper's name such as `c42`.
    pub fn index_of_any(name: &str) -> Option<usize> {
        Self::ALL_NAMES.iter().position(|n| *n == name)
    }
    /// These factors with the rear bogie's set to `[c31, c32, c41, c42]`.
    pub fn with_rear(self, r: [f64; 4]) -> Self {
        Self {
            c31: r[0],
            c32: r[1],
            c41: r[2],
            c42: r[3],
            ..self
        }
    }
    /// Whether a rear-bogie damper differs from c_b (only the 25-DOF model can represent it).
    pub fn rear_differs(&self) -> bool {
        self.rear().iter().any(|&c| c != 1.0)
    }

    /// The factors as `[c11, c12, c21, c22]`.
    pub fn as_array(&self) -> [f64; 4] {
        [self.c11, self.c12, self.c21, self.c22]
    }
    /// Builds the factors from `[c11, c12, c21, c22]`.
    pub fn from_array(a: [f64; 4]) -> Self {
        Self {
            c11: a[0],
            c12: a[1],
            c21: a[2],
            c22: a[3],
            ..Self::HEALTHY
        }
    }
    /// Whether every damper is at c_b.
    pub fn is_healthy(&self) -> bool {
        self.all().iter().all(|&c| c == 1.0)
    }
    /// Index (0..4) of a front-bogie damper name such as `c21`.
    pub fn index_of(name: &str) -> Option<usize> {
        Damper::from_name(name)
            .map(Damper::index)
            .filter(|&i| i < 4)
    }
    /// The factor of damper `d`.
    pub fn get(&self, d: Damper) -> f64 {
        self.all()[d.index()]
    }
}

/// One of the primary dampers, `cjk`: wheel k of wheelset j (the front bogie's four, then the
/// rear bogie's, which only the 25-DOF model can fail). The one vocabulary of dampers: scenario
/// keys, `--damping`, runs.csv columns and reports use its names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum Damper {
    /// Wheel 1 (left) of wheelset 1.
    C11,
    /// Wheel 2 (right) of wheelset 1.
    C12,
    /// Wheel 1 (left) of wheelset 2.
    C21,
    /// Wheel 2 (right) of wheelset 2.
    C22,
    /// Wheel 1 (left) of wheelset 3 (the rear bogie's leading wheelset).
    C31,
    /// Wheel 2 (right) of wheelset 3.
    C32,
    /// Wheel 1 (left) of wheelset 4.
    C41,
    /// Wheel 2 (right) of wheelset 4.
    C42,
}

impl Damper {
    /// The front bogie's dampers in [`DampingFactors::as_array`] order (the paper's four).
    pub const ALL: [Damper; 4] = [Damper::C11, Damper::C12, Damper::C21, Damper::C22];
    /// Every primary damper in [`DampingFactors::all`] order.
    pub const EVERY: [Damper; 8] = [
        Damper::C11,
        Damper::C12,
        Damper::C21,
        Damper::C22,
        Damper::C31,
        Damper::C32,
        Damper::C41,
        Damper::C42,
    ];

    /// Position in [`DampingFactors::all`] (and, for the front four, in
    /// [`DampingFactors::as_array`]).
    pub fn index(self) -> usize {
        self as usize
    }

    /// Name: `c11` … `c42`.
    pub fn name(self) -> &'static str {
        DampingFactors::ALL_NAMES[self.index()]
    }

    /// The damper called `name`, if any.
    pub fn from_name(name: &str) -> Option<Damper> {
        Damper::EVERY.into_iter().find(|d| d.name() == name)
    }
}

/// Read from its name (`c11` … `c42`), as the scenario writes it.
impl<'de> Deserialize<'de> for Damper {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Damper::from_name(&s)
            .ok_or_else(|| serde::de::Error::unknown_variant(&s, &DampingFactors::ALL_NAMES))
    }
}

impl std::fmt::Display for Damper {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
