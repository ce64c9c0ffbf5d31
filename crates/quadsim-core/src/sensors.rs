//! IMU model: REP-145 specific force and body rates, with optional white noise and bias random
//! walk. The random source is handed in by the caller (seeded from config), never global.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Config key `imu`. Continuous-time densities as on a datasheet. Defaults are those of a current
/// consumer MEMS IMU (ICM-42688 class); all 0 gives an ideal IMU.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuParams {
    /// Gyro white-noise density [rad/s/√Hz].
    pub gyro_noise_density: f64,
    /// Gyro bias random walk [rad/s²/√Hz].
    pub gyro_bias_random_walk: f64,
    /// Accelerometer white-noise density [m/s²/√Hz].
    pub accel_noise_density: f64,
    /// Accelerometer bias random walk [m/s³/√Hz].
    pub accel_bias_random_walk: f64,
}

impl Default for ImuParams {
    fn default() -> Self {
        ImuParams {
            gyro_noise_density: 1e-4,
            gyro_bias_random_walk: 1e-5,
            accel_noise_density: 1e-3,
            accel_bias_random_walk: 1e-4,
        }
    }
}

impl ImuParams {
    /// No noise, no bias: the IMU reports the truth.
    pub const IDEAL: ImuParams = ImuParams {
        gyro_noise_density: 0.0,
        gyro_bias_random_walk: 0.0,
        accel_noise_density: 0.0,
        accel_bias_random_walk: 0.0,
    };
}

/// One IMU reading in the body frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImuSample {
    /// Angular velocity [rad/s].
    pub gyro: Vector3<f64>,
    /// Specific force [m/s²]: +g along +z' at rest or in hover (REP-145).
    pub accel: Vector3<f64>,
}

/// The IMU's evolving error state (biases).
#[derive(Clone, Debug, PartialEq)]
pub struct Imu {
    params: ImuParams,
    gyro_bias: Vector3<f64>,
    accel_bias: Vector3<f64>,
}

fn normal3<R: Rng + ?Sized>(rng: &mut R) -> Vector3<f64> {
    Vector3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
}

impl Imu {
    pub fn new(params: ImuParams) -> Self {
        Imu {
            params,
            gyro_bias: Vector3::zeros(),
            accel_bias: Vector3::zeros(),
        }
    }

    /// New noise parameters (a parameter change); the biases carry over.
    pub fn set_params(&mut self, params: ImuParams) {
        self.params = params;
    }

    pub fn is_ideal(&self) -> bool {
        self.params == ImuParams::IDEAL
    }

    /// Per-sample standard deviations `(gyro, accel)` of the white noise at sample period `dt`.
    pub fn noise_std(&self, dt: f64) -> (f64, f64) {
        let s = (1.0 / dt).sqrt();
        (
            self.params.gyro_noise_density * s,
            self.params.accel_noise_density * s,
        )
    }

    /// Reads the true values, advancing the biases by `dt` seconds. Draws nothing from `rng`
    /// when the IMU is ideal, so an ideal run is independent of the seed.
    pub fn sample<R: Rng + ?Sized>(
        &mut self,
        truth: &ImuSample,
        dt: f64,
        rng: &mut R,
    ) -> ImuSample {
        if self.is_ideal() {
            return *truth;
        }
        let p = &self.params;
        let sq = dt.sqrt();
        self.gyro_bias += normal3(rng) * (p.gyro_bias_random_walk * sq);
        self.accel_bias += normal3(rng) * (p.accel_bias_random_walk * sq);
        let (sg, sa) = self.noise_std(dt);
        ImuSample {
            gyro: truth.gyro + self.gyro_bias + normal3(rng) * sg,
            accel: truth.accel + self.accel_bias + normal3(rng) * sa,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg64Mcg;

    fn noisy() -> ImuParams {
        ImuParams {
            gyro_noise_density: 0.01,
            gyro_bias_random_walk: 0.0,
            accel_noise_density: 0.1,
            accel_bias_random_walk: 0.0,
        }
    }

    #[test]
    fn ideal_imu_returns_truth_and_draws_nothing() {
        let mut rng = Pcg64Mcg::seed_from_u64(1);
        let mut imu = Imu::new(ImuParams::IDEAL);
        let t = ImuSample {
            gyro: Vector3::new(1.0, 2.0, 3.0),
            accel: Vector3::new(0.0, 0.0, 9.81),
        };
        assert_eq!(imu.sample(&t, 1e-3, &mut rng), t);
        let mut fresh = Pcg64Mcg::seed_from_u64(1);
        assert_eq!(rng.random::<u64>(), fresh.random::<u64>());
    }

    #[test]
    fn white_noise_has_the_configured_deviation() {
        let mut rng = Pcg64Mcg::seed_from_u64(7);
        let mut imu = Imu::new(noisy());
        let dt = 1e-3;
        let n = 200_000;
        let (mut s2g, mut s2a) = (0.0, 0.0);
        for _ in 0..n {
            let s = imu.sample(&ImuSample::default(), dt, &mut rng);
            s2g += s.gyro.x * s.gyro.x;
            s2a += s.accel.z * s.accel.z;
        }
        let (sg, sa) = ((s2g / n as f64).sqrt(), (s2a / n as f64).sqrt());
        // density · √(rate): 0.01·√1000 and 0.1·√1000; 200k samples give < 1 % sampling error.
        assert!(
            (sg / (0.01 * 1000f64.sqrt()) - 1.0).abs() < 0.01,
            "gyro σ {sg}"
        );
        assert!(
            (sa / (0.1 * 1000f64.sqrt()) - 1.0).abs() < 0.01,
            "accel σ {sa}"
        );
    }

    #[test]
    fn bias_random_walk_grows_as_sqrt_time() {
        // Var(b(T)) = σ_bw² T: over many independent walks of 1 s, the spread matches.
        let params = ImuParams {
            gyro_bias_random_walk: 0.1,
            ..ImuParams::IDEAL
        };
        let mut rng = Pcg64Mcg::seed_from_u64(3);
        let walks = 2000;
        let mut var = 0.0;
        for _ in 0..walks {
            let mut imu = Imu::new(params.clone());
            for _ in 0..1000 {
                imu.sample(&ImuSample::default(), 1e-3, &mut rng);
            }
            var += imu.gyro_bias.x * imu.gyro_bias.x;
        }
        let sd = (var / walks as f64).sqrt();
        assert!((sd / 0.1 - 1.0).abs() < 0.05, "bias σ after 1 s {sd}");
    }

    #[test]
    fn same_seed_same_bits() {
        let run = |seed| {
            let mut rng = Pcg64Mcg::seed_from_u64(seed);
            let mut imu = Imu::new(noisy());
            (0..100)
                .map(|_| {
                    imu.sample(&ImuSample::default(), 1e-3, &mut rng)
                        .gyro
                        .x
                        .to_bits()
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }
}
