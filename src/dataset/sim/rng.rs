//! A small deterministic PRNG: SplitMix64 seeds xoshiro256**; the same seed gives the same
//! numbers on every platform (integer arithmetic only, floats built from the top 53 bits).

/// One step of SplitMix64: mixes `x` into a well-distributed 64-bit value.
pub fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// xoshiro256** seeded through SplitMix64.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        let mut x = seed;
        let s = [
            splitmix64(&mut x),
            splitmix64(&mut x),
            splitmix64(&mut x),
            splitmix64(&mut x),
        ];
        Self { s }
    }

    /// An independent stream for `(seed, a, b)`: e.g. (seed, frame, sensor), so that a frame's
    /// noise does not depend on how many frames or sensors came before.
    pub fn stream(seed: u64, a: u64, b: u64) -> Self {
        let mut x = seed;
        let h1 = splitmix64(&mut x);
        let mut y = h1 ^ a.wrapping_mul(0xd6e8_feb8_6659_fd93);
        let h2 = splitmix64(&mut y);
        let mut z = h2 ^ b.wrapping_mul(0xa076_1d64_78bd_642f);
        Self::new(splitmix64(&mut z))
    }

    pub fn next_u64(&mut self) -> u64 {
        let r = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        r
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [a, b).
    pub fn range(&mut self, [a, b]: [f64; 2]) -> f64 {
        a + (b - a) * self.uniform()
    }

    /// Uniform integer in [0, n) (n > 0; 0 for n = 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            return 0;
        }
        (self.uniform() * n as f64) as usize % n
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.uniform() < p
    }

    /// Standard normal (Box–Muller, one value per call).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// Normal with standard deviation `sigma`.
    pub fn gauss(&mut self, sigma: f64) -> f64 {
        if sigma > 0.0 {
            sigma * self.normal()
        } else {
            0.0
        }
    }

    /// Poisson with mean `lambda` (Knuth's method, chunked for large means).
    pub fn poisson(&mut self, lambda: f64) -> usize {
        if lambda.is_nan() || lambda <= 0.0 {
            return 0;
        }
        let mut left = lambda;
        let mut n = 0;
        while left > 0.0 {
            let l = left.min(20.0);
            left -= l;
            let limit = (-l).exp();
            let mut p = self.uniform();
            while p > limit {
                n += 1;
                p *= self.uniform();
            }
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_numbers_and_sane_moments() {
        let a: Vec<u64> = (0..10)
            .map({
                let mut r = Rng::new(7);
                move |_| r.next_u64()
            })
            .collect();
        let b: Vec<u64> = (0..10)
            .map({
                let mut r = Rng::new(7);
                move |_| r.next_u64()
            })
            .collect();
        assert_eq!(a, b);
        assert_ne!(Rng::new(8).next_u64(), a[0]);
        assert_ne!(
            Rng::stream(7, 1, 0).next_u64(),
            Rng::stream(7, 2, 0).next_u64()
        );
        let mut r = Rng::new(1);
        let n = 20_000;
        let (mut m, mut m2, mut pm) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let x = r.normal();
            m += x;
            m2 += x * x;
            pm += r.poisson(3.0) as f64;
        }
        let n = f64::from(n);
        assert!((m / n).abs() < 0.03, "{}", m / n);
        assert!((m2 / n - 1.0).abs() < 0.05, "{}", m2 / n);
        assert!((pm / n - 3.0).abs() < 0.08, "{}", pm / n);
    }
}
