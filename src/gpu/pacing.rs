//! How many steps each chunk (one dispatch of every kernel) of a batch covers. A chunk's length
//! never changes a run's arithmetic: the kernels carry their state, sums and input cursor across
//! chunks exactly (f32 stores and reloads), and a node's value depends on its index alone, so a
//! run's result depends on its job alone (tests/it/gpu.rs runs one batch in irregular chunks and
//! in fixed ones and compares the bits). What the length sets is time: a hardware GPU is paced
//! so that no dispatch runs longer than ~[`CHUNK_TARGET_MS`] (a display GPU's watchdog resets a
//! device whose dispatch runs for ~2 s), and long enough that a launch and the wait after it
//! stay a small share of the work.

use super::options::Chunks;

/// Device time a paced chunk aims at, in milliseconds.
pub const CHUNK_TARGET_MS: f64 = 50.0;
/// The first paced chunk, in steps: short, so that even a slow device measures it well inside
/// any watchdog (512 steps of 65,536 runs are 3.4e7 system-steps, 0.3 s at a slow 1e8/s).
pub const FIRST_PACED_STEPS: u32 = 512;
/// The shortest paced chunk, in steps.
pub const MIN_PACED_STEPS: u32 = 64;
/// A paced chunk is at most this many times the previous one (timings of short chunks are
/// noisy; a shrink takes effect at once).
pub const MAX_GROWTH: u32 = 4;

/// The chunk lengths of one batch, in order.
#[derive(Debug, Clone)]
pub struct Pacer {
    mode: Mode,
    next: u32,
    max: u32,
}

#[derive(Debug, Clone)]
enum Mode {
    Fixed,
    Paced { target_s: f64 },
    Cycle { lengths: Vec<u32>, at: usize },
}

impl Pacer {
    /// The chunks `chunks` asks for, none longer than `max` steps (the longest the batch's node
    /// ring holds: [`super::schedule::Schedule::chunk_steps`]); `software` says whether the
    /// adapter is a CPU device, whose loop budget `max` already is (no watchdog: fixed chunks).
    pub fn new(chunks: &Chunks, max: u32, software: bool) -> Self {
        let max = max.max(1);
        let paced = |target_ms: f64| Self {
            mode: Mode::Paced {
                target_s: target_ms * 1e-3,
            },
            next: FIRST_PACED_STEPS.min(max),
            max,
        };
        match chunks {
            Chunks::Auto if software => Self::fixed(max),
            Chunks::Auto => paced(CHUNK_TARGET_MS),
            Chunks::Steps(n) => Self::fixed((*n).clamp(1, max)),
            Chunks::PacedMs(ms) => paced(*ms),
            Chunks::Cycle(lengths) if !lengths.is_empty() => Self {
                mode: Mode::Cycle {
                    lengths: lengths.iter().map(|&n| n.clamp(1, max)).collect(),
                    at: 0,
                },
                next: 0,
                max,
            },
            Chunks::Cycle(_) => Self::fixed(max),
        }
    }

    fn fixed(steps: u32) -> Self {
        Self {
            mode: Mode::Fixed,
            next: steps,
            max: steps,
        }
    }

    /// Whether the lengths follow measured time.
    pub fn is_paced(&self) -> bool {
        matches!(self.mode, Mode::Paced { .. })
    }

    /// The next chunk's length in steps (≥ 1, ≤ the `max` of [`Pacer::new`]).
    pub fn next_steps(&mut self) -> u32 {
        match &mut self.mode {
            Mode::Cycle { lengths, at } => {
                let n = lengths[*at % lengths.len()];
                *at += 1;
                n
            }
            _ => self.next,
        }
    }

    /// Records that the last chunk, `steps` long, took `seconds` of device time: a paced
    /// pacer sizes the next for the target (at most [`MAX_GROWTH`] times longer, at least
    /// [`MIN_PACED_STEPS`], at most `max`); the others ignore it.
    pub fn observe(&mut self, steps: u32, seconds: f64) {
        let Mode::Paced { target_s } = self.mode else {
            return;
        };
        let grown = (steps.max(1) as u64 * MAX_GROWTH as u64).min(self.max as u64);
        let want = if seconds.is_finite() && seconds > 0.0 {
            (steps as f64 * target_s / seconds)
                .round()
                .min(grown as f64) as u64
        } else {
            grown
        };
        self.next = want.clamp(MIN_PACED_STEPS.min(self.max) as u64, self.max as u64) as u32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A device of `rate` steps per second (linear in the chunk's length, plus `launch_s` a
    /// chunk) paced from the first chunk: the lengths converge to the target's, never exceed
    /// the ring's maximum, and grow at most 4× a chunk.
    fn run(rate: f64, launch_s: f64, max: u32, chunks: usize) -> Vec<u32> {
        let mut p = Pacer::new(&Chunks::Auto, max, false);
        assert!(p.is_paced());
        let mut out = Vec::new();
        for _ in 0..chunks {
            let n = p.next_steps();
            out.push(n);
            p.observe(n, launch_s + n as f64 / rate);
        }
        out
    }

    #[test]
    fn paced_chunks_reach_the_target_time_within_the_ring() {
        // 1e5 steps/s: the target's 5,000 steps, from 512 by ×4 at most: 512, 2048, 5000, ….
        let slow = run(1e5, 0.0, 8192, 6);
        assert_eq!(slow[0], FIRST_PACED_STEPS);
        assert_eq!(slow[1], 4 * FIRST_PACED_STEPS);
        assert!(slow[2..].iter().all(|&n| n == 5000), "{slow:?}");
        // A device so fast that the target wants more than the ring holds: the ring's maximum.
        let fast = run(1e9, 0.0, 8192, 6);
        assert_eq!(&fast[..3], &[512, 2048, 8192]);
        assert!(fast[3..].iter().all(|&n| n == 8192));
        // A device so slow that 512 steps overrun the target 10×: the next chunk shrinks at once,
        // to the target's length (not below the minimum).
        let crawl = run(1e3, 0.0, 8192, 3);
        assert_eq!(crawl, vec![512, MIN_PACED_STEPS, MIN_PACED_STEPS]);
        let sub = run(2e3, 0.0, 8192, 3);
        assert_eq!(sub, vec![512, 100, 100]);
        // A launch cost is part of what the pacer sees: it settles below the launch-free length
        // but keeps each chunk within the target.
        let launch = run(1e5, 0.01, 8192, 12);
        let last = *launch.last().unwrap();
        assert!(
            0.01 + last as f64 / 1e5 <= CHUNK_TARGET_MS * 1e-3 + 1e-9,
            "{launch:?}"
        );
        assert!(last > 3000, "{launch:?}");
    }

    #[test]
    fn fixed_cycled_and_software_chunks_ignore_the_clock() {
        let mut soft = Pacer::new(&Chunks::Auto, 388, true);
        assert!(!soft.is_paced());
        soft.observe(388, 10.0);
        assert_eq!(soft.next_steps(), 388);
        let mut steps = Pacer::new(&Chunks::Steps(100_000), 300, false);
        steps.observe(300, 1e-6);
        assert_eq!(steps.next_steps(), 300, "clamped to the ring's maximum");
        let mut cycle = Pacer::new(&Chunks::Cycle(vec![1, 37, 500]), 300, false);
        let got: Vec<u32> = (0..5).map(|_| cycle.next_steps()).collect();
        assert_eq!(got, vec![1, 37, 300, 1, 37]);
        // A paced pacer given no usable time grows by the factor, not to infinity.
        let mut p = Pacer::new(&Chunks::PacedMs(50.0), 8192, true);
        assert_eq!(p.next_steps(), 512);
        p.observe(512, 0.0);
        assert_eq!(p.next_steps(), 2048);
        p.observe(2048, f64::NAN);
        assert_eq!(p.next_steps(), 8192);
    }
}
