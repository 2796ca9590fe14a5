//! The band filters of the step kernels, on the host: which kernel outputs each band set
//! filters (its *channels*), the filters' coefficients in the kernels' well-conditioned form,
//! their packing after a system's own units, and each set's window covariance from the
//! read-back sums.
//!
//! # The realization
//! A band set's filter is scipy's two sections (`engine::band::Sos`), each
//! H(z) = (b₀ + b₁z⁻¹ + b₂z⁻²)/(1 + a₁z⁻¹ + a₂z⁻²) with a complex pole pair p, p̄ near z = 1
//! (|p| ≈ 0.99 for a few Hz at 2,048 Hz). In f32 the direct form's a₁ ≈ −1.98 and a₂ ≈ 0.98
//! round by ~6e-8, which moves the poles by ~6e-8/|p − p̄| ≈ 3e-6, a fifth of a percent of their
//! distance 1 − |p| from the unit circle, and its states carry the signal ~1/(1 − |p|)² times
//! amplified: the band's RMS is off by 9e-5 to 4e-4, its samples by 1.6e-4 to 5.9e-4 of the RMS
//! (4–9 and 5–8 Hz, measured by the test below). The kernels run
//! each section instead as a complex first-order recursion, with A − I stored in place of A (as
//! the modal kernel stores Λ − I), derived here in f64 from the section:
//! * H(z) = d + (c₁z + c₂)/(z² + a₁z + a₂), d = b₀, c₁ = b₁ − a₁b₀, c₂ = b₂ − a₂b₀;
//! * p = σ + iω with σ = −a₁/2, ω = √(a₂ − a₁²/4), and σ − 1 = −(a₁ + 2)/2 formed in f64 (no
//!   cancellation left for f32); the residue R = (c₁p + c₂)/(2iω), so that
//!   H(z) = d + R/(z − p) + R̄/(z − p̄);
//! * with q = √R a complex state ξ_{n+1} = p ξ_n + q u_n and y_n = d u_n + 2 Re(q ξ_n) realizes
//!   it (2 Re(q · qU/(z − p)) = R/(z − p) + R̄/(z − p̄)); q splits R evenly between B and C, so
//!   the state is as large as the signal it carries (a balanced realization).
//!
//! In real form, ξ = r + im: y = d u + 2(q_re r − q_im m) and (r, m) += ((σ − 1) r − ω m +
//! q_re u, ω r + (σ − 1) m + q_im u). The increment is small against the state, so the state's
//! f32 rounding is ~ε per step and the pole's rounding ~ε·|σ − 1, ω|: on the same input the band
//! RMS agrees with f64 to 2e-8–2e-7 and the samples to ~4e-7 of the RMS (docs/engines.md, "Band
//! filters on the GPU").
//!
//! # The channels
//! The kernels output the half-sums and half-differences of a system's mirror pairs in place of
//! the points ([`super::layout::output_pairs`]); the filters are linear, so a set filters, for
//! each of its points, that point's kernel output and its mirror partner's, and the host turns
//! the channels' covariance back to the points ([`super::layout::PointsBasis`]): a
//! left-minus-right band feature is then filtered from its own half-difference and does not
//! cancel in f32. Per window the kernels keep, per channel, the Kahan sums of z² and, per pair
//! of channels of one set, those of (z_i − z_j)²; the host forms
//! `E[z_i z_j]` = (`E[z_i²]` + `E[z_j²]` − `E[(z_i − z_j)²]`) / 2 in f64, as for the broadband
//! window covariance.

use crate::engine::band::{BandSet, Section};

use super::layout::KernelLimit;

pub use super::layout::{BAND_CHANNELS_MAX, BAND_PAIRS_MAX, BAND_PAIR_BLOCKS_MAX, BAND_UNITS_MAX};

/// One section in the kernels' form (module docs): A − I = [[σ − 1, −ω], [ω, σ − 1]],
/// B = (q_re, q_im), C = 2(q_re, −q_im), D = d.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModalSection {
    pub sigma_m1: f64,
    pub omega: f64,
    pub q: [f64; 2],
    pub d: f64,
}

impl ModalSection {
    /// The form of `s`, derived in f64; an error for a section whose poles are real.
    pub fn of(s: &Section) -> Result<Self, KernelLimit> {
        let [b0, b1, b2] = s.b;
        let [a1, a2] = s.a;
        let omega2 = a2 - 0.25 * a1 * a1;
        if omega2.is_nan() || omega2 <= 0.0 {
            return Err(KernelLimit::RealPoles { a1, a2 });
        }
        let (sigma, omega) = (-0.5 * a1, omega2.sqrt());
        let (c1, c2) = (b1 - a1 * b0, b2 - a2 * b0);
        // R = (c₁p + c₂)/(2iω) = (c₁ω − i(c₁σ + c₂))/(2ω).
        let (re, im) = (0.5 * c1, -(c1 * sigma + c2) / (2.0 * omega));
        // q = √R, the principal root.
        let m = re.hypot(im);
        let qr = (0.5 * (m + re)).sqrt();
        let qi = if qr > 0.0 {
            im / (2.0 * qr)
        } else {
            (0.5 * (m - re)).sqrt()
        };
        Ok(Self {
            sigma_m1: -0.5 * (a1 + 2.0),
            omega,
            q: [qr, qi],
            d: b0,
        })
    }

    /// One sample `u` in f64 with states (r, m): the output, the states advanced (the kernels'
    /// arithmetic, for the tests of the form).
    pub fn step(&self, s: &mut [f64; 2], u: f64) -> f64 {
        let [r, m] = *s;
        let y = self.d * u + 2.0 * (self.q[0] * r - self.q[1] * m);
        s[0] = r + ((self.sigma_m1 * r - self.omega * m) + self.q[0] * u);
        s[1] = m + ((self.omega * r + self.sigma_m1 * m) + self.q[1] * u);
        y
    }
}

/// The band plan of one system's runs: per band set, the kernel outputs it filters.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BandChannels {
    /// Per set: its channels, kernel output indices ascending (its points and their mirror
    /// partners); the kernels number them set after set.
    pub sets: Vec<Vec<usize>>,
}

impl BandChannels {
    /// The channels of `bands` for a system of `p` outputs whose kernels output the mirror
    /// `pairs`' half-sums and half-differences; an error names what the kernels cannot take.
    pub fn new(bands: &[BandSet], p: usize, pairs: &[(usize, usize)]) -> Result<Self, KernelLimit> {
        let mut sets = Vec::with_capacity(bands.len());
        for b in bands {
            if let Some(&q) = b.points.iter().find(|&&q| q >= p) {
                return Err(KernelLimit::BandOutput {
                    lo_hz: b.band_hz[0],
                    hi_hz: b.band_hz[1],
                    output: q,
                    outputs: p,
                });
            }
            let mut ch: Vec<usize> = b.points.clone();
            for &(l, r) in pairs {
                if b.points.contains(&l) || b.points.contains(&r) {
                    ch.extend([l, r]);
                }
            }
            ch.sort_unstable();
            ch.dedup();
            sets.push(ch);
        }
        let plan = Self { sets };
        let (nz, zq) = (plan.channel_count(), plan.pair_count());
        if nz > BAND_CHANNELS_MAX || zq > BAND_PAIRS_MAX {
            let list = bands
                .iter()
                .zip(&plan.sets)
                .map(|(b, c)| {
                    format!(
                        "[{}, {}] Hz on {} points ({} channels)",
                        b.band_hz[0],
                        b.band_hz[1],
                        b.points.len(),
                        c.len()
                    )
                })
                .collect::<Vec<_>>()
                .join(", ");
            return Err(KernelLimit::BandChannels {
                sets: list,
                channels: nz,
                pairs: zq,
            });
        }
        Ok(plan)
    }

    /// Channels over all sets (the class's `band_channels`).
    pub fn channel_count(&self) -> u32 {
        self.sets.iter().map(Vec::len).sum::<usize>() as u32
    }

    /// Pairs of channels of one set, over all sets (the class's `band_pairs`).
    pub fn pair_count(&self) -> u32 {
        self.sets
            .iter()
            .map(|c| c.len() * c.len().saturating_sub(1) / 2)
            .sum::<usize>() as u32
    }

    /// The pairs (i, j), i < j, of channels (numbered over all sets) whose (z_i − z_j)² the
    /// kernels sum: set after set, each in packed order.
    pub fn pairs(&self) -> Vec<(usize, usize)> {
        let mut out = Vec::with_capacity(self.pair_count() as usize);
        let mut first = 0;
        for c in &self.sets {
            for i in 0..c.len() {
                for j in i + 1..c.len() {
                    out.push((first + i, first + j));
                }
            }
            first += c.len();
        }
        out
    }

    /// The kernels' band units for `bands` at step `dt_s` (appended to a system's own units):
    /// per channel one 4×4 unit, columns (σ − 1, ω, q_re, q_im) of sections 0 and 1, then
    /// (d₀, d₁, kernel output, 0), then zeros; then the pair table, 16 entries a unit (4 a
    /// column), each pair as i + 16·j (i < j < [`BAND_CHANNELS_MAX`]; a padding entry 0 is the
    /// pair (0, 0), whose difference is 0). Integers are stored as f32 values (exact), not as bits.
    pub fn units(&self, bands: &[BandSet], dt_s: f64) -> Result<Vec<[f32; 16]>, KernelLimit> {
        let mut units = Vec::new();
        for (b, ch) in bands.iter().zip(&self.sets) {
            let sos = b.sos(dt_s);
            let [s0, s1] = [
                ModalSection::of(&sos.sections[0])?,
                ModalSection::of(&sos.sections[1])?,
            ];
            for &q in ch {
                let mut u = [0f32; 16];
                for (k, s) in [s0, s1].iter().enumerate() {
                    u[4 * k..4 * k + 4].copy_from_slice(&[
                        s.sigma_m1 as f32,
                        s.omega as f32,
                        s.q[0] as f32,
                        s.q[1] as f32,
                    ]);
                }
                u[8] = s0.d as f32;
                u[9] = s1.d as f32;
                u[10] = q as f32;
                units.push(u);
            }
        }
        let pairs = self.pairs();
        for chunk in pairs.chunks(16) {
            let mut u = [0f32; 16];
            for (e, &(i, j)) in chunk.iter().enumerate() {
                u[e] = (i + 16 * j) as f32;
            }
            units.push(u);
        }
        Ok(units)
    }

    /// Every set's band covariance over its points (`engine::pairs` order over the set's
    /// points) in one window, from the channels' mean squares `ms` (numbered over all sets) and
    /// the pairs' `E[(z_i − z_j)²]` `d` ([`Self::pairs`] order), in f64: the channels'
    /// covariance, then through `basis` (the mirror pairs' half-sums and half-differences back
    /// to the points, [`super::layout::PointsBasis`]; `None`: the channels are the points).
    pub fn covariance(
        &self,
        bands: &[BandSet],
        basis: Option<&super::layout::PointsBasis>,
        ms: &[f64],
        d: &[f64],
    ) -> Vec<Vec<f64>> {
        let (mut first, mut k) = (0, 0);
        let mut out = Vec::with_capacity(self.sets.len());
        for (b, ch) in bands.iter().zip(&self.sets) {
            let n = ch.len();
            // The channels' packed covariance (diagonal included).
            let mut c = vec![0.0; crate::engine::pair_count(n)];
            for (at, (i, j)) in crate::engine::pairs(n).enumerate() {
                c[at] = if i == j {
                    ms[first + i]
                } else {
                    let v = 0.5 * (ms[first + i] + ms[first + j] - d[k]);
                    k += 1;
                    v
                };
            }
            let local = |o: usize| ch.iter().position(|&x| x == o).expect("a set's channel");
            let terms = |pt: usize| -> Vec<(usize, f64)> {
                match basis {
                    Some(bs) => bs.terms(pt).map(|(o, w)| (local(o), w)).collect(),
                    None => vec![(local(pt), 1.0)],
                }
            };
            let t: Vec<Vec<(usize, f64)>> = b.points.iter().map(|&pt| terms(pt)).collect();
            let at = |a: usize, b: usize| c[crate::engine::pair_index(n, a.min(b), a.max(b))];
            let m = b.points.len();
            out.push(
                crate::engine::pairs(m)
                    .map(|(i, j)| {
                        let mut v = 0.0;
                        for &(a, wa) in &t[i] {
                            for &(b, wb) in &t[j] {
                                v += wa * wb * at(a, b);
                            }
                        }
                        v
                    })
                    .collect(),
            );
            first += n;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::band::butter_bandpass;

    /// Guards the derivation: each section's form in f64 reproduces scipy's direct form
    /// (`Sos::step`) sample for sample, to 1e-12 of the response's largest value, over 20 s of
    /// a red-ish random input at 2,048 Hz, for the built-in band and a narrower one.
    #[test]
    fn modal_sections_reproduce_the_direct_form() {
        let dt = 1.0 / 2048.0;
        for [f1, f2] in [[4.0, 9.0], [5.0, 8.0], [50.0, 400.0]] {
            let sos = butter_bandpass(f1, f2, dt);
            let form = sos.sections.map(|s| ModalSection::of(&s).unwrap());
            let (mut sd, mut sm) = ([0.0; 4], [[0.0; 2]; 2]);
            let (mut x, mut seed, mut worst, mut largest) = (0.0f64, 7u64, 0.0f64, 0.0f64);
            for _ in 0..40_960 {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                x = 0.95 * x + ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
                let want = sos.step(&mut sd, x);
                let mid = form[0].step(&mut sm[0], x);
                let got = form[1].step(&mut sm[1], mid);
                worst = worst.max((got - want).abs());
                largest = largest.max(want.abs());
            }
            assert!(
                worst <= 1e-12 * largest,
                "[{f1}, {f2}]: {worst:e} of {largest:e}"
            );
        }
    }

    /// Guards the reason for the form: over 20 s at 2,048 Hz of a red-ish random input with a
    /// strong 1.1 Hz and an in-band 6.3 Hz line, the kernels' arithmetic in f32 (the coefficients
    /// rounded as the units hold them; `mirror::band_step`'s operations) keeps the band's RMS
    /// to 1e-5 of the f64 direct form's and its samples to 1e-5 of its RMS, where scipy's direct
    /// form run in f32 loses over ten times more (measured: RMS 2e-8–2e-7 and samples ~4e-7,
    /// against 9e-5–4e-4 and 1.6e-4–5.9e-4).
    #[test]
    fn modal_form_in_f32_keeps_the_digits_the_direct_form_loses() {
        let dt = 1.0 / 2048.0;
        for [f1, f2] in [[4.0, 9.0], [5.0, 8.0]] {
            let band = BandSet {
                band_hz: [f1, f2],
                points: vec![0],
            };
            let sos = band.sos(dt);
            let ch = BandChannels::new(std::slice::from_ref(&band), 1, &[]).unwrap();
            let unit = ch.units(std::slice::from_ref(&band), dt).unwrap()[0];
            let (mut s64, mut s32, mut sd) = ([0.0f64; 4], [0f32; 4], [0f32; 4]);
            let (mut x, mut seed) = (0.0f64, 11u64);
            let (mut e_modal, mut e_direct, mut ref_ss) = (0.0f64, 0.0f64, 0.0f64);
            let (mut ss_modal, mut ss_direct) = (0.0f64, 0.0f64);
            for n in 0..40_960 {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                x = 0.95 * x + ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
                let t = n as f64 * dt;
                let u = x
                    + 5.0 * (std::f64::consts::TAU * 1.1 * t).sin()
                    + 3.0 * (std::f64::consts::TAU * 6.3 * t + 0.3).sin();
                let want = sos.step(&mut s64, u);
                let (next, modal) = crate::gpu::mirror::band_step(&unit, s32, u as f32);
                s32 = next;
                // scipy's direct form II transposed in f32.
                let mut v = u as f32;
                for (sec, st) in sos.sections.iter().zip(sd.chunks_exact_mut(2)) {
                    let b = sec.b.map(|c| c as f32);
                    let a = sec.a.map(|c| c as f32);
                    let y = b[0] * v + st[0];
                    st[0] = b[1] * v - a[0] * y + st[1];
                    st[1] = b[2] * v - a[1] * y;
                    v = y;
                }
                if n >= 4096 {
                    ref_ss += want * want;
                    ss_modal += (modal as f64).powi(2);
                    ss_direct += (v as f64).powi(2);
                    e_modal += (modal as f64 - want).powi(2);
                    e_direct += (v as f64 - want).powi(2);
                }
            }
            let rms_rel = |ss: f64| ((ss / ref_ss).sqrt() - 1.0).abs();
            let (em, ed) = ((e_modal / ref_ss).sqrt(), (e_direct / ref_ss).sqrt());
            eprintln!(
                "[{f1}, {f2}] Hz in f32: A − I form RMS {:.1e}, samples {em:.1e}; direct form \
                 RMS {:.1e}, samples {ed:.1e}",
                rms_rel(ss_modal),
                rms_rel(ss_direct)
            );
            assert!(
                rms_rel(ss_modal) <= 1e-5 && em <= 1e-5,
                "[{f1}, {f2}]: {em:e}"
            );
            assert!(ed >= 10.0 * em, "[{f1}, {f2}]: direct {ed:e}, A − I {em:e}");
        }
    }

    /// Guards the channel plan: a set's points with their mirror partners, the pairs set by
    /// set, the limits refused with a message that names the plan.
    #[test]
    fn channels_close_over_mirror_pairs_and_limits_are_named() {
        let pairs = [(0, 4), (1, 5), (2, 6), (3, 7)];
        let bands = [
            BandSet {
                band_hz: [4.0, 9.0],
                points: vec![0],
            },
            BandSet {
                band_hz: [5.0, 8.0],
                points: vec![0, 4, 8],
            },
        ];
        let c = BandChannels::new(&bands, 14, &pairs).unwrap();
        assert_eq!(c.sets, vec![vec![0, 4], vec![0, 4, 8]]);
        assert_eq!((c.channel_count(), c.pair_count()), (5, 4));
        assert_eq!(c.pairs(), vec![(0, 1), (2, 3), (2, 4), (3, 4)]);
        assert_eq!(c.units(&bands, 1.0 / 2048.0).unwrap().len(), 5 + 1);
        let big = [BandSet {
            band_hz: [4.0, 9.0],
            points: (0..14).collect(),
        }];
        assert!(BandChannels::new(&big, 14, &pairs).is_ok());
        let two = [big[0].clone(), big[0].clone()];
        let e = BandChannels::new(&two, 14, &pairs).unwrap_err();
        assert!(
            matches!(&e, KernelLimit::BandChannels { channels: 28, .. })
                && e.to_string().contains("[4, 9] Hz on 14 points"),
            "{e}"
        );
        let e = BandChannels::new(&bands, 6, &[]).unwrap_err();
        assert!(
            matches!(
                e,
                KernelLimit::BandOutput {
                    output: 8,
                    outputs: 6,
                    ..
                }
            ),
            "{e}"
        );
    }
}
