//! The DDIM reverse process exactly as diffusers' `DDIMScheduler.step` computes it for epsilon
//! prediction with eta = 0 (DESIGN.md §4.6, paper NOTES: squaredcos_cap_v2, clip_sample,
//! set_alpha_to_one, steps_offset 0, "leading" spacing: 100 train / 10 inference steps give
//! timesteps 90, 80, …, 0). Arithmetic is f32 like diffusers'.

use crate::PolicyError;

/// DDIM settings, as in `policy.json` `scheduler`.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct DdimConfig {
    pub num_train_timesteps: usize,
    pub num_inference_steps: usize,
    pub clip_sample: bool,
    pub clip_sample_range: f32,
    pub set_alpha_to_one: bool,
}

impl Default for DdimConfig {
    fn default() -> Self {
        Self {
            num_train_timesteps: 100,
            num_inference_steps: 10,
            clip_sample: true,
            clip_sample_range: 1.0,
            set_alpha_to_one: true,
        }
    }
}

/// A DDIM sampler: the schedule plus the reverse step.
#[derive(Debug, Clone)]
pub struct Ddim {
    config: DdimConfig,
    alphas_cumprod: Vec<f32>,
    final_alpha_cumprod: f32,
    timesteps: Vec<i64>,
    step_ratio: i64,
}

/// Glide's cosine schedule (diffusers `betas_for_alpha_bar` with the cosine transform), in f64
/// like Python floats, then stored as f32 like `torch.tensor(betas, dtype=float32)`.
pub fn squaredcos_cap_v2_betas(num_train_timesteps: usize) -> Vec<f32> {
    let alpha_bar = |t: f64| {
        ((t + 0.008) / 1.008 * std::f64::consts::PI / 2.0)
            .cos()
            .powi(2)
    };
    (0..num_train_timesteps)
        .map(|i| {
            let t1 = i as f64 / num_train_timesteps as f64;
            let t2 = (i + 1) as f64 / num_train_timesteps as f64;
            (1.0 - alpha_bar(t2) / alpha_bar(t1)).min(0.999) as f32
        })
        .collect()
}

/// `torch.cumprod(1 - betas)` for f32 betas (torch accumulates in f64 on the CPU).
pub fn alphas_cumprod(betas: &[f32]) -> Vec<f32> {
    let mut acc = 1.0f64;
    betas
        .iter()
        .map(|&b| {
            acc *= f64::from(1.0f32 - b);
            acc as f32
        })
        .collect()
}

impl Ddim {
    /// Builds the schedule. Errors name the setting at fault.
    pub fn new(config: DdimConfig) -> Result<Self, PolicyError> {
        let (n, k) = (config.num_train_timesteps, config.num_inference_steps);
        if n == 0 || k == 0 || k > n {
            return Err(PolicyError::Input(format!(
                "scheduler: num_inference_steps {k} must be within 1..={n} (num_train_timesteps)"
            )));
        }
        let acp = alphas_cumprod(&squaredcos_cap_v2_betas(n));
        Self::with_alphas_cumprod(config, acp)
    }

    /// Builds the schedule from given `alphas_cumprod` (e.g. the trainer's, from `policy.json`).
    pub fn with_alphas_cumprod(
        config: DdimConfig,
        alphas_cumprod: Vec<f32>,
    ) -> Result<Self, PolicyError> {
        let (n, k) = (config.num_train_timesteps, config.num_inference_steps);
        if n == 0 || k == 0 || k > n || alphas_cumprod.len() != n {
            return Err(PolicyError::Input(format!(
                "scheduler: {} alphas_cumprod for {n} train steps and {k} inference steps",
                alphas_cumprod.len()
            )));
        }
        if alphas_cumprod
            .iter()
            .any(|a| !a.is_finite() || *a <= 0.0 || *a > 1.0)
        {
            return Err(PolicyError::Input(
                "scheduler: alphas_cumprod must lie in (0, 1]".into(),
            ));
        }
        let step_ratio = (n / k) as i64;
        let timesteps = (0..k as i64).rev().map(|i| i * step_ratio).collect();
        let final_alpha_cumprod = if config.set_alpha_to_one {
            1.0
        } else {
            alphas_cumprod[0]
        };
        Ok(Self {
            config,
            alphas_cumprod,
            final_alpha_cumprod,
            timesteps,
            step_ratio,
        })
    }

    /// The inference timesteps, descending (90, 80, …, 0 by default).
    pub fn timesteps(&self) -> &[i64] {
        &self.timesteps
    }

    /// The cumulative alpha products of the training schedule.
    pub fn alphas_cumprod(&self) -> &[f32] {
        &self.alphas_cumprod
    }

    /// The settings.
    pub fn config(&self) -> &DdimConfig {
        &self.config
    }

    /// One reverse step from `timestep` in place: `sample` becomes x_{t-ratio} given the predicted
    /// noise `eps` (diffusers `DDIMScheduler.step`, epsilon prediction, eta = 0).
    pub fn step(&self, eps: &[f32], timestep: i64, sample: &mut [f32]) {
        let idx = timestep.clamp(0, self.alphas_cumprod.len() as i64 - 1) as usize;
        let a_t = self.alphas_cumprod[idx];
        let prev = timestep - self.step_ratio;
        let a_prev = if prev >= 0 {
            self.alphas_cumprod[prev as usize]
        } else {
            self.final_alpha_cumprod
        };
        let b_t = 1.0 - a_t;
        let (sqrt_a_t, sqrt_b_t) = (a_t.sqrt(), b_t.sqrt());
        let (sqrt_a_prev, sqrt_dir) = (a_prev.sqrt(), (1.0 - a_prev).sqrt());
        let r = self.config.clip_sample_range;
        for (x, &e) in sample.iter_mut().zip(eps) {
            let mut x0 = (*x - sqrt_b_t * e) / sqrt_a_t;
            if self.config.clip_sample {
                x0 = x0.clamp(-r, r);
            }
            *x = sqrt_a_prev * x0 + sqrt_dir * e;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_timesteps_are_leading_spacing() {
        let d = Ddim::new(DdimConfig::default()).unwrap();
        assert_eq!(d.timesteps(), &[90, 80, 70, 60, 50, 40, 30, 20, 10, 0]);
    }

    #[test]
    fn cosine_schedule_is_monotone_and_capped() {
        let b = squaredcos_cap_v2_betas(100);
        assert!(b.windows(2).all(|w| w[0] <= w[1]), "betas rise");
        assert!(b.iter().all(|&x| x > 0.0 && x <= 0.999));
        assert_eq!(b[99], 0.999);
        let a = alphas_cumprod(&b);
        assert!(a.windows(2).all(|w| w[0] > w[1]));
    }

    #[test]
    fn last_step_with_alpha_one_returns_clipped_x0() {
        let d = Ddim::new(DdimConfig::default()).unwrap();
        let a0 = d.alphas_cumprod()[0];
        let eps = [0.5f32, -0.2];
        let mut x = [0.3f32, 5.0];
        d.step(&eps, 0, &mut x);
        let x0 = (0.3 - (1.0 - a0).sqrt() * 0.5) / a0.sqrt();
        assert!((x[0] - x0).abs() < 1e-7);
        assert_eq!(x[1], 1.0, "x0 is clipped to the range");
    }

    #[test]
    fn rejects_bad_schedule() {
        let cfg = DdimConfig {
            num_inference_steps: 0,
            ..DdimConfig::default()
        };
        assert!(Ddim::new(cfg).is_err());
    }
}
