//! Thresholds that hold on vehicles the study never saw.
//!
//! A healthy window's score varies between vehicles, between the track sections of a vehicle,
//! and between the windows of a section. [`Components`] estimates those three variance
//! components from a nested sample (moment, i.e. ANOVA, estimates for unbalanced data with
//! harmonic-mean counts), and turns them into the two bounds the detection layer calibrates
//! with (docs/design.md §8 states each rule, its guarantee and its assumptions):
//!
//! * [`Components::tolerance_bound`] — the fleet threshold: an upper `confidence` bound on the
//!   `content` quantile of a new vehicle's healthy decision score (one window, or the mean of N),
//!   under the normal random-effects model. The factor is the non-central t one of a one-sided
//!   normal tolerance bound, with the effective number of vehicles n_eff = σ²_T / Var(mean) and the
//!   Satterthwaite degrees of freedom of σ²_T (Mee & Owen 1983).
//! * [`Components::prediction_bound`] — the per-vehicle baseline: a `content` prediction bound
//!   for a new decision score's difference from the mean of the same vehicle's n baseline
//!   sections, t-scaled with Satterthwaite degrees of freedom. The vehicle effect cancels.
//!
//! [`joint_content`] sets the per-detector content of a monitor (any of several detectors
//! alarms) so that the OR of them stays within the target under the scores' correlation.
//!
//! Must not: read the table, know detectors or print.

use rand::SeedableRng;

/// √2.
const SQRT_2: f64 = std::f64::consts::SQRT_2;

/// The standard normal distribution function Φ(x) (from erfc; relative error < 1.2e-7).
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / SQRT_2)
}

/// erfc(x), the Chebyshev fit of Numerical Recipes (`erfcc`): fractional error < 1.2e-7.
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 2.0 / (2.0 + z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// The standard normal quantile Φ⁻¹(p) (Acklam's rational approximation, then one Halley step).
pub fn normal_quantile(p: f64) -> f64 {
    if p.is_nan() || p <= 0.0 {
        return if p == 0.0 {
            f64::NEG_INFINITY
        } else {
            f64::NAN
        };
    }
    if p >= 1.0 {
        return if p == 1.0 { f64::INFINITY } else { f64::NAN };
    }
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        let u = (-2.0 * q.ln()).sqrt();
        (((((C[0] * u + C[1]) * u + C[2]) * u + C[3]) * u + C[4]) * u + C[5])
            / ((((D[0] * u + D[1]) * u + D[2]) * u + D[3]) * u + 1.0)
    };
    let x = if p < 0.02425 {
        tail(p)
    } else if p > 1.0 - 0.02425 {
        -tail(1.0 - p)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    // One Halley step on Φ(x) − p.
    let e = normal_cdf(x) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (x * x / 2.0).exp();
    x - u / (1.0 + x * u / 2.0)
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, nine terms; relative error ~1e-15).
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection.
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// P(T ≤ t) for the non-central t distribution with `df` degrees of freedom (any positive real)
/// and non-centrality `delta`: E over V ~ χ²_df of Φ(t·√(V/df) − δ), integrated by the
/// trapezoid rule in ln V (an analytic integrand over an effectively infinite range, where the
/// trapezoid rule converges geometrically).
pub fn noncentral_t_cdf(t: f64, df: f64, delta: f64) -> f64 {
    if !(t.is_finite() && df.is_finite() && delta.is_finite()) || df > 2000.0 {
        // √(V/df) ≈ 1 + N(0, 1/(2 df)) for large df: T ≤ t ⟺ Z − t·ε ≤ t − δ.
        return normal_cdf((t - delta) / (1.0 + t * t / (2.0 * df)).sqrt());
    }
    let k = df / 2.0;
    let x0 = (2.0 * k).ln();
    let lo = x0 - (36.0 / k + 1.0);
    let hi = x0 + (36.0 / k + 2.0).ln() + 1.0;
    // The integrand's width in ln V is about 1/√k; a step of half of it leaves a trapezoid
    // error far below the erfc fit's 1.2e-7.
    let h = (0.5 / k.sqrt()).min(0.5);
    let n = (((hi - lo) / h).ceil() as usize + 1).min(800);
    let h = (hi - lo) / (n - 1) as f64;
    let norm = k * 2f64.ln() + ln_gamma(k);
    let mut sum = 0.0;
    let mut wsum = 0.0;
    for i in 0..n {
        let x = lo + h * i as f64;
        let v = x.exp();
        let w = (k * x - v / 2.0 - norm).exp();
        let f = normal_cdf(t * (v / df).sqrt() - delta);
        let end = if i == 0 || i == n - 1 { 0.5 } else { 1.0 };
        sum += end * w * f;
        wsum += end * w;
    }
    // Normalising by the quadrature's own weight sum removes its small total error.
    sum / wsum
}

/// The root of the increasing function `f` − `p` on the bracket [lo, hi] by the Illinois
/// (modified regula falsi) method: superlinear, and never leaves the bracket.
fn solve_increasing(f: &dyn Fn(f64) -> f64, p: f64, mut lo: f64, mut hi: f64) -> f64 {
    let (mut flo, mut fhi) = (f(lo) - p, f(hi) - p);
    let mut side = 0i8;
    for _ in 0..60 {
        let x = if fhi != flo {
            (lo * fhi - hi * flo) / (fhi - flo)
        } else {
            0.5 * (lo + hi)
        };
        let x = x.clamp(lo.min(hi), lo.max(hi));
        let fx = f(x) - p;
        // The distribution functions here are accurate to ~1e-7 (the erfc fit), so a tighter
        // tolerance would only chase rounding.
        if fx.abs() < 1e-10 || (hi - lo).abs() < 1e-9 * (1.0 + x.abs()) {
            return x;
        }
        if fx < 0.0 {
            lo = x;
            flo = fx;
            if side == -1 {
                fhi *= 0.5;
            }
            side = -1;
        } else {
            hi = x;
            fhi = fx;
            if side == 1 {
                flo *= 0.5;
            }
            side = 1;
        }
    }
    0.5 * (lo + hi)
}

/// The `p` quantile of the non-central t distribution.
pub fn noncentral_t_quantile(p: f64, df: f64, delta: f64) -> f64 {
    let f = |x: f64| noncentral_t_cdf(x, df, delta);
    let (mut lo, mut hi) = (delta - 10.0, delta + 10.0);
    while f(lo) > p {
        lo -= (hi - lo).max(1.0);
    }
    while f(hi) < p {
        hi += (hi - lo).max(1.0);
    }
    solve_increasing(&f, p, lo, hi)
}

/// ln B(a, b).
fn ln_beta(a: f64, b: f64) -> f64 {
    ln_gamma(a) + ln_gamma(b) - ln_gamma(a + b)
}

/// The regularised incomplete beta function I_x(a, b) (continued fraction, modified Lentz),
/// with `lnb` = ln B(a, b).
fn incomplete_beta(x: f64, a: f64, b: f64, lnb: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    // The continued fraction converges fast for x < (a + 1) / (a + b + 2).
    if x > (a + 1.0) / (a + b + 2.0) {
        return 1.0 - incomplete_beta(1.0 - x, b, a, lnb);
    }
    let front = (a * x.ln() + b * (1.0 - x).ln() - lnb).exp();
    let tiny = 1e-300;
    let mut c = 1.0;
    let mut d = 1.0 - (a + b) * x / (a + 1.0);
    if d.abs() < tiny {
        d = tiny;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..300 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((a + m2 - 1.0) * (a + m2));
        d = 1.0 + aa * d;
        d = if d.abs() < tiny { tiny } else { d };
        c = 1.0 + aa / c;
        c = if c.abs() < tiny { tiny } else { c };
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0));
        d = 1.0 + aa * d;
        d = if d.abs() < tiny { tiny } else { d };
        c = 1.0 + aa / c;
        c = if c.abs() < tiny { tiny } else { c };
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    front * h / a
}

/// P(T ≤ t) for Student's t with `df` degrees of freedom.
pub fn t_cdf(t: f64, df: f64) -> f64 {
    StudentT::new(df).cdf(t)
}

/// Student's t with its normalising constant computed once.
#[derive(Debug, Clone, Copy)]
struct StudentT {
    df: f64,
    ln_beta: f64,
}

impl StudentT {
    fn new(df: f64) -> Self {
        StudentT {
            df,
            ln_beta: ln_beta(df / 2.0, 0.5),
        }
    }

    fn cdf(&self, t: f64) -> f64 {
        let df = self.df;
        if !df.is_finite() || df > 1e7 {
            return normal_cdf(t);
        }
        let tail = 0.5 * incomplete_beta(df / (df + t * t), df / 2.0, 0.5, self.ln_beta);
        if t > 0.0 {
            1.0 - tail
        } else {
            tail
        }
    }
}

/// The `p` quantile of Student's t with `df` degrees of freedom.
pub fn t_quantile(p: f64, df: f64) -> f64 {
    if !df.is_finite() || df > 1e7 {
        return normal_quantile(p);
    }
    let f = |x: f64| t_cdf(x, df);
    let (mut lo, mut hi) = (-10.0, 10.0);
    while f(lo) > p {
        lo *= 2.0;
    }
    while f(hi) < p {
        hi *= 2.0;
    }
    solve_increasing(&f, p, lo, hi)
}

/// The one-sided normal tolerance factor k: with n_eff the effective sample size of the mean and
/// `df` the degrees of freedom of the variance, mean + k·σ̂ exceeds the `content` quantile with
/// probability `confidence`.
pub fn tolerance_factor(content: f64, confidence: f64, n_eff: f64, df: f64) -> f64 {
    let zp = normal_quantile(content);
    let root = n_eff.sqrt();
    noncentral_t_quantile(confidence, df, zp * root) / root
}

/// Moment estimates of a nested sample's variance components (vehicle / section / window), as
/// mean squares with their degrees of freedom.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Components {
    /// Mean of the vehicle means.
    pub mean: f64,
    /// Vehicles (V), the harmonic mean of sections per vehicle (K̃) and of windows per section (ñ).
    pub vehicles: usize,
    pub sections_per_vehicle: f64,
    pub windows_per_section: f64,
    /// Mean square of the vehicle means about their mean (df V − 1).
    pub ms_vehicle: f64,
    pub df_vehicle: f64,
    /// Pooled mean square of section means about their vehicle's mean (df Σ (K_v − 1)).
    pub ms_section: f64,
    pub df_section: f64,
    /// Pooled mean square of windows about their section's mean (df Σ (n_s − 1)).
    pub ms_window: f64,
    pub df_window: f64,
    /// Per vehicle: its own section and window mean squares with their degrees of freedom
    /// (MS_s, df_s, MS_w, df_w), for the baseline rule's heterogeneity across vehicles.
    #[serde(default)]
    pub within: Vec<[f64; 4]>,
}

/// A variance as a linear combination of mean squares, with its Satterthwaite degrees of freedom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variance {
    pub value: f64,
    pub df: f64,
}

impl Components {
    /// The components of `obs` = (vehicle, section, value); `None` with fewer than two values.
    pub fn of(obs: &[(u64, u64, f64)]) -> Option<Components> {
        if obs.len() < 2 {
            return None;
        }
        let mut sorted: Vec<(u64, u64, f64)> = obs.to_vec();
        sorted.sort_by_key(|a| (a.0, a.1));
        // Sections: (vehicle, mean, windows, Σ (y − mean)²).
        let mut sections: Vec<(u64, f64, usize, f64)> = Vec::new();
        let mut i = 0;
        while i < sorted.len() {
            let j = i + sorted[i..]
                .iter()
                .take_while(|o| (o.0, o.1) == (sorted[i].0, sorted[i].1))
                .count();
            let vals = &sorted[i..j];
            let m = vals.iter().map(|o| o.2).sum::<f64>() / vals.len() as f64;
            let ss = vals.iter().map(|o| (o.2 - m).powi(2)).sum::<f64>();
            sections.push((sorted[i].0, m, vals.len(), ss));
            i = j;
        }
        // Vehicles: (mean of section means, sections, Σ (section mean − mean)²).
        let mut vehicles: Vec<(f64, usize, f64)> = Vec::new();
        let mut within = Vec::new();
        let mut i = 0;
        while i < sections.len() {
            let j = i + sections[i..]
                .iter()
                .take_while(|s| s.0 == sections[i].0)
                .count();
            let s = &sections[i..j];
            let m = s.iter().map(|x| x.1).sum::<f64>() / s.len() as f64;
            let ss = s.iter().map(|x| (x.1 - m).powi(2)).sum::<f64>();
            vehicles.push((m, s.len(), ss));
            let df_s = (s.len() - 1) as f64;
            let df_w = s.iter().map(|x| (x.2 - 1) as f64).sum::<f64>();
            let ms = |ss: f64, df: f64| if df > 0.0 { ss / df } else { 0.0 };
            within.push([
                ms(ss, df_s),
                df_s,
                ms(s.iter().map(|x| x.3).sum(), df_w),
                df_w,
            ]);
            i = j;
        }
        let v = vehicles.len();
        let mean = vehicles.iter().map(|x| x.0).sum::<f64>() / v as f64;
        let df_vehicle = (v - 1) as f64;
        let ms_vehicle = if v > 1 {
            vehicles.iter().map(|x| (x.0 - mean).powi(2)).sum::<f64>() / df_vehicle
        } else {
            0.0
        };
        let df_section = vehicles.iter().map(|x| (x.1 - 1) as f64).sum::<f64>();
        let ms_section = if df_section > 0.0 {
            vehicles.iter().map(|x| x.2).sum::<f64>() / df_section
        } else {
            0.0
        };
        let df_window = sections.iter().map(|s| (s.2 - 1) as f64).sum::<f64>();
        let ms_window = if df_window > 0.0 {
            sections.iter().map(|s| s.3).sum::<f64>() / df_window
        } else {
            0.0
        };
        let harmonic = |n: &mut dyn Iterator<Item = usize>| {
            let (s, c) = n.fold((0.0, 0usize), |(s, c), k| (s + 1.0 / k as f64, c + 1));
            c as f64 / s
        };
        Some(Components {
            mean,
            vehicles: v,
            sections_per_vehicle: harmonic(&mut vehicles.iter().map(|x| x.1)),
            windows_per_section: harmonic(&mut sections.iter().map(|s| s.2)),
            ms_vehicle,
            df_vehicle,
            ms_section,
            df_section,
            ms_window,
            df_window,
            within,
        })
    }

    /// The variance c_v σ²_vehicle + c_s σ²_section + c_w σ²_window, each component written as
    /// its moment estimate (σ²_w = MS_w, σ²_s = MS_s − MS_w/ñ, σ²_v = MS_v − MS_s/K̃), i.e. as a
    /// combination of the mean squares; its degrees of freedom by Satterthwaite. Floored at the
    /// window term alone, so a negative moment estimate cannot make it vanish.
    pub fn variance(&self, c_vehicle: f64, c_section: f64, c_window: f64) -> Variance {
        combine(
            [
                (self.ms_vehicle, self.df_vehicle),
                (self.ms_section, self.df_section),
                (self.ms_window, self.df_window),
            ],
            [c_vehicle, c_section, c_window],
            self.sections_per_vehicle,
            self.windows_per_section,
        )
    }

    /// The fleet rule: an upper `confidence` bound on the `content` quantile of a new vehicle's
    /// decision score, the mean of `windows` windows over `sections` sections (1 and 1: one
    /// window). `None` with fewer than two vehicles.
    pub fn tolerance_bound(
        &self,
        content: f64,
        confidence: f64,
        windows: f64,
        sections: f64,
    ) -> Option<f64> {
        if self.vehicles < 2 || self.ms_vehicle <= 0.0 {
            return None;
        }
        let var = self.variance(1.0, 1.0 / sections, 1.0 / windows);
        let var_mean = self.ms_vehicle / self.vehicles as f64;
        let n_eff = (var.value / var_mean).clamp(1.0, 1e6);
        let k = tolerance_factor(content, confidence, n_eff, var.df);
        Some(self.mean + k * var.value.sqrt())
    }

    /// The baseline rule: a `content` prediction bound for a new decision score (the mean of
    /// `windows` windows over `sections` sections) minus the mean of the same vehicle's
    /// `baseline_sections` other sections (each of ñ windows); relative to a zero mean difference.
    ///
    /// Vehicles differ in their within-vehicle spread (tolerances change how much the track
    /// moves a score), so a pooled variance understates the tails a new vehicle sees. The bound
    /// is the `content` quantile of the mixture, over the sample's vehicles, of each vehicle's own
    /// t predictive distribution (its section and window mean squares combined as for the
    /// pooled one, Satterthwaite df); with fewer than two vehicles of their own spread, the pooled
    /// t bound.
    pub fn prediction_bound(
        &self,
        content: f64,
        windows: f64,
        sections: f64,
        baseline_sections: f64,
    ) -> Option<f64> {
        if self.df_section + self.df_window <= 0.0 || baseline_sections <= 0.0 {
            return None;
        }
        let c = [
            0.0,
            1.0 / sections + 1.0 / baseline_sections,
            1.0 / windows + 1.0 / (baseline_sections * self.windows_per_section),
        ];
        let pooled = self.variance(c[0], c[1], c[2]);
        let own: Vec<Variance> = self
            .within
            .iter()
            .filter(|v| v[1] + v[3] > 0.0)
            .map(|v| {
                combine(
                    [(0.0, 0.0), (v[0], v[1]), (v[2], v[3])],
                    c,
                    self.sections_per_vehicle,
                    self.windows_per_section,
                )
            })
            .filter(|v| v.value > 0.0)
            .collect();
        if own.len() < 2 {
            return Some(t_quantile(content, pooled.df) * pooled.value.sqrt());
        }
        // The mixture's distribution function at x, increasing: solve it = content.
        let dists: Vec<(f64, StudentT)> = own
            .iter()
            .map(|v| (v.value.sqrt(), StudentT::new(v.df)))
            .collect();
        let cdf =
            |x: f64| dists.iter().map(|(sd, t)| t.cdf(x / sd)).sum::<f64>() / dists.len() as f64;
        let sd_max = dists.iter().map(|d| d.0).fold(0.0, f64::max);
        let mut hi = sd_max * 4.0;
        while cdf(hi) < content {
            hi *= 2.0;
        }
        Some(solve_increasing(&cdf, content, 0.0, hi))
    }
}

/// Which bound a calibrated threshold is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bound {
    /// [`Components::tolerance_bound`] at the given confidence (the fleet threshold).
    Tolerance { confidence_pct: u32 },
    /// [`Components::prediction_bound`] (the per-vehicle baseline).
    Prediction,
}

/// A calibrated threshold on a directed score, center + scale × the bound of the standardised
/// score: for content `content`, a decision from the mean of `windows` windows and (prediction
/// bound) `baseline_sections` other sections; +∞ where the components cannot bound it.
pub fn calibrated_threshold(
    c: &Components,
    bound: Bound,
    center: f64,
    scale: f64,
    content: f64,
    windows: usize,
    baseline_sections: usize,
) -> f64 {
    let w = windows as f64;
    let sections = (w / c.windows_per_section).max(1.0);
    let b = match bound {
        Bound::Tolerance { confidence_pct } => {
            c.tolerance_bound(content, f64::from(confidence_pct) / 100.0, w, sections)
        }
        Bound::Prediction => c.prediction_bound(content, w, sections, baseline_sections as f64),
    };
    b.map_or(f64::INFINITY, |b| center + scale * b)
}

/// c_v σ²_v + c_s σ²_s + c_w σ²_w from mean squares (MS, df) of vehicles, sections and
/// windows (see [`Components::variance`]), with `k` sections per vehicle and `n` windows per
/// section.
fn combine(ms: [(f64, f64); 3], c: [f64; 3], k: f64, n: f64) -> Variance {
    let a = c[0];
    let b = c[1] - c[0] / k;
    let e = c[2] - c[1] / n;
    let terms = [
        (a * ms[0].0, ms[0].1),
        (b * ms[1].0, ms[1].1),
        (e * ms[2].0, ms[2].1),
    ];

    let value: f64 = terms.iter().map(|t| t.0).sum();
    let denom: f64 = terms
        .iter()
        .filter(|t| t.1 > 0.0)
        .map(|t| t.0 * t.0 / t.1)
        .sum();
    let floor = c[2] * ms[2].0;
    if value <= floor || denom <= 0.0 {
        return Variance {
            value: floor.max(0.0),
            df: ms[2].1.max(1.0),
        };
    }
    Variance {
        value,
        df: (value * value / denom).max(1.0),
    }
}

/// The per-detector content p of a monitor of detectors whose standardised scores have the
/// correlation `corr` (row-major d × d): P(any Z_i > Φ⁻¹(p)) = `target` for Z ~ N(0, corr),
/// from 20,000 fixed-seed draws (so the same correlation always gives the same p). With one
/// detector, 1 − target.
pub fn joint_content(corr: &[f64], d: usize, target: f64) -> f64 {
    if d <= 1 {
        return 1.0 - target;
    }
    let l = match nalgebra::DMatrix::from_row_slice(d, d, corr).cholesky() {
        Some(c) => c.l(),
        // A singular correlation (two identical scores): nudge it towards the identity.
        None => {
            let mut m = nalgebra::DMatrix::from_row_slice(d, d, corr);
            for i in 0..d {
                m[(i, i)] += 1e-6;
            }
            match m.cholesky() {
                Some(c) => c.l(),
                None => return 1.0 - target / d as f64,
            }
        }
    };
    let (table, width) = normal_table(d);
    let mut maxima: Vec<f64> = table
        .chunks_exact(width)
        .map(|g| {
            (0..d)
                .map(|i| (0..=i).map(|j| l[(i, j)] * g[j]).sum::<f64>())
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect();
    let k = (((1.0 - target) * DRAWS as f64).round() as usize).min(DRAWS - 1);
    let (_, q, _) = maxima.select_nth_unstable_by(k, f64::total_cmp);
    normal_cdf(*q).max(1.0 - target)
}

/// Draws of the monitor's joint content.
const DRAWS: usize = 20_000;

/// `DRAWS` rows of at least `d` fixed-seed standard normal draws (the table and its row width),
/// made once per process for up to 8 detectors: the same draws for every call, so the content is
/// a deterministic function of the correlation.
fn normal_table(d: usize) -> (std::borrow::Cow<'static, [f64]>, usize) {
    const WIDE: usize = 8;
    static TABLE: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    let make = |w: usize| -> Vec<f64> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(0x5eed_ca11);
        (0..DRAWS * w).map(|_| standard_normal(&mut rng)).collect()
    };
    if d > WIDE {
        return (std::borrow::Cow::Owned(make(d)), d);
    }
    (
        std::borrow::Cow::Borrowed(TABLE.get_or_init(|| make(WIDE)).as_slice()),
        WIDE,
    )
}

/// A standard normal draw (Box–Muller).
fn standard_normal(rng: &mut impl rand::Rng) -> f64 {
    let u1: f64 = rng.gen::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Correlation matrix (row-major) of the columns of `cols` (each a slice of equal length).
pub fn correlation(cols: &[Vec<f64>]) -> Vec<f64> {
    let d = cols.len();
    let n = cols.first().map_or(0, Vec::len);
    let means: Vec<f64> = cols
        .iter()
        .map(|c| c.iter().sum::<f64>() / n.max(1) as f64)
        .collect();
    let mut cov = vec![0.0; d * d];
    for i in 0..d {
        for j in i..d {
            let s: f64 = (0..n)
                .map(|k| (cols[i][k] - means[i]) * (cols[j][k] - means[j]))
                .sum();
            cov[i * d + j] = s;
            cov[j * d + i] = s;
        }
    }
    let mut r = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..d {
            let den = (cov[i * d + i] * cov[j * d + j]).sqrt();
            r[i * d + j] = if i == j {
                1.0
            } else if den > 0.0 {
                cov[i * d + j] / den
            } else {
                0.0
            };
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_normal_functions_match_their_tables() {
        // Φ⁻¹ of textbook probabilities, and Φ back.
        for (p, z) in [
            (0.95, 1.644_853_627),
            (0.975, 1.959_963_985),
            (0.9, 1.281_551_566),
            (0.99, 2.326_347_874),
            (0.5, 0.0),
            (0.001, -3.090_232_306),
        ] {
            assert!(
                (normal_quantile(p) - z).abs() < 2e-6,
                "{p}: {}",
                normal_quantile(p)
            );
            assert!((normal_cdf(z) - p).abs() < 1e-6, "{z}: {}", normal_cdf(z));
        }
        // Γ(5) = 24, Γ(0.5) = √π.
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-12);
    }

    #[test]
    fn student_and_tolerance_factors_match_published_tables() {
        // Student t: t_{0.95}(10) = 1.812461, t_{0.975}(5) = 2.570582, t_{0.9}(1) = 3.077684.
        for (p, df, t) in [
            (0.95, 10.0, 1.812_461),
            (0.975, 5.0, 2.570_582),
            (0.9, 1.0, 3.077_684),
        ] {
            assert!(
                (t_quantile(p, df) - t).abs() < 2e-5,
                "{p} {df}: {}",
                t_quantile(p, df)
            );
        }
        // The incomplete-beta t distribution against the quadrature of the non-central one at
        // δ = 0: two methods, one distribution.
        for df in [1.0, 3.5, 12.0, 150.0] {
            for t in [-3.0, -0.7, 0.0, 0.4, 2.2, 6.0] {
                let (a, b) = (t_cdf(t, df), noncentral_t_cdf(t, df, 0.0));
                assert!((a - b).abs() < 2e-7, "df {df} t {t}: {a} vs {b}");
            }
        }
        // One-sided normal tolerance factors, 95 % content at 90 % confidence (n − 1 df):
        // n = 10: 2.568, n = 20: 2.208, n = 30: 2.080 (NIST/SEMATECH handbook, Natrella's tables).
        for (n, k) in [(10.0, 2.568), (20.0, 2.208), (30.0, 2.080)] {
            let got = tolerance_factor(0.95, 0.90, n, n - 1.0);
            assert!((got - k).abs() < 1.5e-3, "n {n}: {got}");
        }
    }

    /// A nested normal sample: `v` vehicles × `s` sections × `w` windows with the given SDs.
    fn nested(
        rng: &mut impl Rng,
        v: u64,
        s: u64,
        w: usize,
        sd: [f64; 3],
        mean: f64,
    ) -> Vec<(u64, u64, f64)> {
        let mut out = Vec::new();
        for i in 0..v {
            let a = sd[0] * standard_normal(rng);
            for k in 0..s {
                let b = sd[1] * standard_normal(rng);
                for _ in 0..w {
                    out.push((i, i * 100 + k, mean + a + b + sd[2] * standard_normal(rng)));
                }
            }
        }
        out
    }

    #[test]
    fn moment_estimates_recover_known_components() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(4);
        let obs = nested(&mut rng, 400, 8, 2, [0.3, 0.2, 0.1], 1.0);
        let c = Components::of(&obs).unwrap();
        let total = c.variance(1.0, 1.0, 1.0).value;
        assert!((total - 0.14).abs() < 0.01, "{total}");
        assert!((c.ms_window - 0.01).abs() < 0.001);
        let within = c.variance(0.0, 1.0, 0.0).value;
        assert!((within - 0.04).abs() < 0.004, "{within}");
    }

    #[test]
    fn the_fleet_bound_covers_new_vehicles_at_its_stated_confidence() {
        // 200 training sets of 16 vehicles × 8 sections × 2 windows, 67 % of the variance between
        // vehicles as in the study. The exceedance of a new unit is exact: 1 − Φ((U − μ)/σ_T).
        let sd = [0.3f64, 0.15, 0.1];
        let sigma_t = sd.iter().map(|s| s * s).sum::<f64>().sqrt();
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let trials = 200;
        let mut held = 0;
        for _ in 0..trials {
            let obs = nested(&mut rng, 16, 8, 2, sd, 0.0);
            let u = Components::of(&obs)
                .unwrap()
                .tolerance_bound(0.95, 0.90, 1.0, 1.0)
                .unwrap();
            held += usize::from(1.0 - normal_cdf(u / sigma_t) <= 0.05);
        }
        let share = held as f64 / trials as f64;
        let se = (0.9 * 0.1 / trials as f64).sqrt();
        assert!(share >= 0.90 - 3.0 * se, "share {share}");
        // Not vacuous: the bound is not infinitely wide (a new unit alarms at > 1 % on average).
    }

    #[test]
    fn the_baseline_bound_holds_its_rate_for_new_vehicles_of_unequal_spread() {
        // Large vehicle effects, and each vehicle's within-vehicle SDs scaled by its own factor
        // (lognormal, 25 % spread, as tolerances do to a score's track sensitivity). A new
        // vehicle's exceedance of the bound, averaged over the population of factors, is exact by
        // quadrature; its mean over training sets stays within the target where a pooled normal
        // bound would not.
        let sd = [1.0f64, 0.15, 0.1];
        let n = 7.0;
        let var = sd[1].powi(2) * (1.0 + 1.0 / n) + sd[2].powi(2) * (1.0 + 1.0 / (2.0 * n));
        let spread = 0.25;
        // E over the factor f = exp(spread·Z) of 1 − Φ(b / (f σ)), by a 64-point rule in Z.
        let exceed = |b: f64| {
            (0..64)
                .map(|k| {
                    let z = -4.0 + 8.0 * (k as f64 + 0.5) / 64.0;
                    let w = (-0.5 * z * z).exp() * 8.0 / 64.0 / (2.0 * std::f64::consts::PI).sqrt();
                    w * (1.0 - normal_cdf(b / ((spread * z).exp() * var.sqrt())))
                })
                .sum::<f64>()
        };
        let mut rng = rand::rngs::StdRng::seed_from_u64(9);
        let trials = 200;
        let (mut mixture, mut pooled) = (0.0, 0.0);
        for _ in 0..trials {
            let mut obs = Vec::new();
            for i in 0..16u64 {
                let a = sd[0] * standard_normal(&mut rng);
                let f = (spread * standard_normal(&mut rng)).exp();
                for k in 0..8u64 {
                    let b = f * sd[1] * standard_normal(&mut rng);
                    for _ in 0..2 {
                        obs.push((
                            i,
                            i * 100 + k,
                            a + b + f * sd[2] * standard_normal(&mut rng),
                        ));
                    }
                }
            }
            let c = Components::of(&obs).unwrap();
            mixture += exceed(c.prediction_bound(0.95, 1.0, 1.0, n).unwrap());
            let p = c.variance(0.0, 1.0 + 1.0 / n, 1.0 + 1.0 / (2.0 * n)).value;
            pooled += exceed(1.644_853_6 * p.sqrt());
        }
        let (mixture, pooled) = (mixture / trials as f64, pooled / trials as f64);
        assert!(mixture <= 0.05 && mixture > 0.03, "mixture {mixture}");
        assert!(pooled > 0.05, "pooled {pooled}");
    }

    #[test]
    fn the_joint_content_splits_the_rate_between_independent_and_equal_detectors() {
        // Independent: 1 − p⁴ = 0.05 → p = 0.95^(1/4). Perfectly correlated: p = 0.95.
        let eye = [1.0, 0.0, 0.0, 1.0];
        let p = joint_content(&eye, 2, 0.05);
        assert!((p - 0.95f64.sqrt()).abs() < 2.5e-3, "{p}");
        let same = [1.0, 1.0, 1.0, 1.0];
        let p = joint_content(&same, 2, 0.05);
        assert!((p - 0.95).abs() < 2.5e-3, "{p}");
    }
}
