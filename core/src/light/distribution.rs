//! Light selection ∝ luminance power ([`LightDistribution`]).

use super::*;

/// Light selection ∝ luminance power over a caller-lent CDF (`docs/method.md` rule 10).
///
/// Light `i` has weight `w_i = lum(power_i)` (Rec. 709: 0.212671, 0.715160, 0.072169), or 0
/// when that is not finite and positive (invalid lights, lights that emit nothing, overflow).
/// The CDF holds the normalised prefix sums (accumulated in `f64`, last non-zero entry exactly
/// 1); the probability of light `i` is `cdf[i] − cdf[i−1]`, which is exactly what
/// [`Self::sample`] draws it with, so [`Self::pdf`] and `sample` always agree and
/// zero-weight lights are never chosen.
///
/// # Examples
/// ```
/// use bdpm_core::light::{Light, LightDistribution};
/// let lights = [
///     Light::Point { position: [0.0; 3], intensity: [1.0; 3] },
///     Light::Point { position: [0.0; 3], intensity: [3.0; 3] },
///     Light::Point { position: [0.0; 3], intensity: [f32::NAN; 3] },
/// ];
/// let mut cdf = [0.0f32; 3];
/// let dist = LightDistribution::new(&lights, &mut cdf).unwrap();
/// assert!((dist.pdf(1) - 0.75).abs() < 1e-6);
/// assert_eq!(dist.pdf(2), 0.0);
/// assert_eq!(dist.sample(0.1).map(|s| s.0), Some(0));
/// assert_eq!(dist.sample(0.9).map(|s| s.0), Some(1));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightDistribution<'a> {
    cdf: &'a [f32],
    total: f32,
}

impl<'a> LightDistribution<'a> {
    /// Builds the distribution over `lights` into the first `lights.len()` entries of `cdf`.
    ///
    /// # Errors
    /// [`CapacityError`] when `cdf.len() < lights.len()`.
    pub fn new(lights: &[Light], cdf: &'a mut [f32]) -> Result<Self, CapacityError> {
        Self::new_filtered(lights, cdf, |_| true)
    }

    /// As [`Self::new`], but lights for which `keep` is false get weight 0 (never chosen,
    /// `pdf` 0) — e.g. the distribution of next-event estimation over the lights that are
    /// not delta lights.
    ///
    /// # Errors
    /// [`CapacityError`] when `cdf.len() < lights.len()`.
    ///
    /// # Examples
    /// ```
    /// use bdpm_core::light::{Light, LightDistribution};
    /// let lights = [
    ///     Light::Point { position: [0.0; 3], intensity: [1.0; 3] },
    ///     Light::Environment { radiance: [1.0; 3], scene_center: [0.0; 3], scene_radius: 1.0 },
    /// ];
    /// let mut cdf = [0.0f32; 2];
    /// let nee = LightDistribution::new_filtered(&lights, &mut cdf, |l| !l.is_delta()).unwrap();
    /// assert_eq!(nee.pdf(0), 0.0);
    /// assert_eq!(nee.pdf(1), 1.0);
    /// ```
    pub fn new_filtered(
        lights: &[Light],
        cdf: &'a mut [f32],
        keep: impl Fn(&Light) -> bool,
    ) -> Result<Self, CapacityError> {
        let selection_weight = |l: &Light| if keep(l) { selection_weight(l) } else { 0.0 };
        let n = lights.len();
        let available = cdf.len();
        let Some(cdf) = cdf.get_mut(..n) else {
            return Err(CapacityError {
                needed: n,
                available,
            });
        };
        let mut total = 0.0f64;
        for l in lights {
            total += f64::from(selection_weight(l));
        }
        if !(total > 0.0 && total.is_finite()) {
            cdf.fill(0.0);
            return Ok(Self { cdf, total: 0.0 });
        }
        let mut acc = 0.0f64;
        let mut last_nonzero = 0;
        for (i, (c, l)) in cdf.iter_mut().zip(lights).enumerate() {
            let w = selection_weight(l);
            if w > 0.0 {
                last_nonzero = i;
            }
            acc += f64::from(w);
            *c = (acc / total) as f32;
        }
        // Exactly 1 from the last light that can be chosen on.
        for c in cdf.iter_mut().skip(last_nonzero) {
            *c = 1.0;
        }
        Ok(Self {
            cdf,
            total: total as f32,
        })
    }

    /// Number of lights.
    #[inline]
    pub fn len(&self) -> usize {
        self.cdf.len()
    }

    /// True when there are no lights.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.cdf.is_empty()
    }

    /// Sum of the lights' luminance powers (W); 0 when no light can be chosen. With every
    /// light emitting a constant flux, this is the luminance of every photon's
    /// `flux / probability` (the `ē′₀` of `docs/method.md` rule 10).
    #[inline]
    pub fn total(&self) -> f32 {
        self.total
    }

    /// Picks a light from `u ∈ [0, 1)`: `(index, probability)`. `u` is clamped into
    /// `[0, 1)`; `None` when no light has positive power or `u` is NaN.
    pub fn sample(&self, u: f32) -> Option<(usize, f32)> {
        if self.total <= 0.0 || u.is_nan() {
            return None;
        }
        let u = u.clamp(0.0, ONE_MINUS_EPSILON);
        let i = self.cdf.partition_point(|&c| c <= u);
        let p = self.pdf(i);
        (p > 0.0).then_some((i, p))
    }

    /// Probability with which [`Self::sample`] picks light `index` (0 out of range or when no
    /// light can be chosen).
    pub fn pdf(&self, index: usize) -> f32 {
        if self.total <= 0.0 {
            return 0.0;
        }
        let hi = match self.cdf.get(index) {
            Some(&c) => c,
            None => return 0.0,
        };
        let lo = match index.checked_sub(1).and_then(|j| self.cdf.get(j)) {
            Some(&c) => c,
            None => 0.0,
        };
        hi - lo
    }
}

/// `lum(power)` when finite and positive, else 0.
fn selection_weight(l: &Light) -> f32 {
    let w = lum(l.power());
    if w > 0.0 && w.is_finite() { w } else { 0.0 }
}
