//! Seeded random numbers for the simulator: xoshiro256** (Blackman & Vigna,
//! "Scrambled linear pseudorandom number generators", ACM TOMS 47(4), 2021)
//! seeded through SplitMix64 (Steele, Lea & Flood, OOPSLA 2014, the seeding
//! its authors recommend), normals by Box-Muller.
//!
//! Why a generator of our own and not `rand`/`rand_distr`: the simulator's
//! output must be byte-identical for a seed, across platforms and across
//! releases of its dependencies (`rand`'s value streams are not stable
//! across major versions, `rand_distr`'s normal sampler neither). Each output
//! stream (one IMU, the Kinect, the scenario draws) has its own generator,
//! derived from the seed and the stream's name, so that streams can be made
//! in parallel and in any order, and adding a draw to one stream does not
//! shift the others.

/// SplitMix64 step: the seeding generator.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a of a stream name: stable, platform-independent.
fn fnv1a(name: &str) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in name.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

/// xoshiro256** with a cached second Box-Muller normal.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
    spare_normal: Option<f64>,
}

impl Rng {
    /// The generator of stream `name` for `seed`.
    pub fn stream(seed: u64, name: &str) -> Self {
        let mut sm = seed ^ fnv1a(name).rotate_left(17);
        // Two rounds of mixing so that neighbouring seeds and similar names
        // start far apart.
        let _ = splitmix64(&mut sm);
        let s = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Rng {
            s,
            spare_normal: None,
        }
    }

    /// The next 64 random bits of the stream.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1), 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform in a `[lo, hi]` pair.
    pub fn within(&mut self, r: [f64; 2]) -> f64 {
        self.range(r[0], r[1])
    }

    /// Uniform integer in `lo..=hi`.
    pub fn int(&mut self, lo: usize, hi: usize) -> usize {
        let span = (hi - lo + 1) as u64;
        lo + (self.next_u64() % span) as usize
    }

    /// -1 or +1.
    pub fn sign(&mut self) -> f64 {
        if self.next_u64() & 1 == 0 {
            -1.0
        } else {
            1.0
        }
    }

    /// Standard normal (Box-Muller; the second value of each pair is kept).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        // u1 in (0, 1] so that ln is finite.
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare_normal = Some(r * s);
        r * c
    }

    /// Normal with standard deviation `sd`, clamped to ±`limit`·sd.
    pub fn normal_limited(&mut self, sd: f64, limit: f64) -> f64 {
        (self.normal() * sd).clamp(-limit * sd, limit * sd)
    }

    /// A vector of three independent standard normals.
    pub fn normal3(&mut self) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(self.normal(), self.normal(), self.normal())
    }

    /// A uniformly distributed unit vector.
    pub fn unit3(&mut self) -> nalgebra::Vector3<f64> {
        loop {
            let v = self.normal3();
            let n = v.norm();
            if n > 1e-6 {
                return v / n;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = {
            let mut r = Rng::stream(7, "imu/T");
            (0..4).map(|_| r.next_u64()).collect()
        };
        let b: Vec<u64> = {
            let mut r = Rng::stream(7, "imu/T");
            (0..4).map(|_| r.next_u64()).collect()
        };
        let c: Vec<u64> = {
            let mut r = Rng::stream(7, "imu/RA");
            (0..4).map(|_| r.next_u64()).collect()
        };
        let d: Vec<u64> = {
            let mut r = Rng::stream(8, "imu/T");
            (0..4).map(|_| r.next_u64()).collect()
        };
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }

    #[test]
    fn normals_have_unit_variance() {
        let mut r = Rng::stream(1, "test");
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.01, "{var}");
        let u: Vec<f64> = (0..n).map(|_| r.uniform()).collect();
        assert!(u.iter().all(|x| (0.0..1.0).contains(x)));
        let um = u.iter().sum::<f64>() / n as f64;
        assert!((um - 0.5).abs() < 0.005, "{um}");
    }
}
