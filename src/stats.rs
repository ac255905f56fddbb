//! Statistics shared by the tests and the bench command: chi-square goodness of fit
//! and the error metrics of the references.

/// Pearson's chi-square test. Bins whose expected count is below `min_expected` are
/// pooled (the test's approximation needs about five per bin). Returns the p-value.
pub fn chi_square_test(observed: &[f64], expected: &[f64], min_expected: f64) -> f64 {
    assert_eq!(observed.len(), expected.len());
    let mut idx: Vec<usize> = (0..observed.len()).collect();
    idx.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
    let (mut chi2, mut dof) = (0.0, 0i64);
    let (mut pool_o, mut pool_e) = (0.0, 0.0);
    for i in idx {
        if expected[i] < min_expected {
            pool_o += observed[i];
            pool_e += expected[i];
            if pool_e >= min_expected {
                chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
                dof += 1;
                pool_o = 0.0;
                pool_e = 0.0;
            }
        } else {
            chi2 += (observed[i] - expected[i]).powi(2) / expected[i];
            dof += 1;
        }
    }
    if pool_e > 0.0 {
        chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
        dof += 1;
    } else if pool_o > 0.0 {
        // Samples where the pdf says none can fall: reject outright.
        return 0.0;
    }
    let dof = (dof - 1).max(1) as f64;
    chi_square_sf(chi2, dof)
}

/// Survival function of the chi-square distribution: the regularized upper incomplete
/// gamma function Q(k/2, x/2).
pub fn chi_square_sf(x: f64, k: f64) -> f64 {
    gamma_q(k / 2.0, x / 2.0)
}

pub fn ln_gamma(x: f64) -> f64 {
    // Lanczos approximation (g = 7, n = 9), accurate to ~1e-15 for x > 0.
    const C: [f64; 9] = [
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
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Regularized upper incomplete gamma Q(a, x) (Numerical Recipes: series below a+1,
/// continued fraction above).
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    if x < a + 1.0 {
        let mut sum = 1.0 / a;
        let mut del = sum;
        let mut ap = a;
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - ln_gamma(a)).exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (-x + a * x.ln() - ln_gamma(a)).exp() * h
    }
}

/// Two-sided quantile of Student's t distribution with `dof` degrees of freedom: the
/// x with P(|T| > x) = `p`. By bisection on the tail, which is integrated with
/// Simpson's rule in the variable u = 1/(1 + t²/ν) where the density is smooth.
pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
    // P(|T| > x) = I_{ν/(ν+x²)}(ν/2, 1/2), the regularised incomplete beta function.
    let tail = |x: f64| -> f64 {
        let z = dof / (dof + x * x);
        let (a, b) = (dof / 2.0, 0.5);
        let ln_beta = ln_gamma(a) + ln_gamma(b) - ln_gamma(a + b);
        // ∫_0^z u^(a−1)(1−u)^(b−1) du with u = z·v^(1/a) removes the u^(a−1) singularity.
        let n = 2000;
        let f = |v: f64| -> f64 {
            if v <= 0.0 {
                return 0.0;
            }
            let u = z * v.powf(1.0 / a);
            (1.0 - u).powf(b - 1.0) * z.powf(a) / a
        };
        let h = 1.0 / n as f64;
        let mut sum = f(0.0) + f(1.0);
        for i in 1..n {
            sum += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        (sum * h / 3.0 / ln_beta.exp()).min(1.0)
    };
    let (mut lo, mut hi) = (0.0f64, 1e4f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if tail(mid) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// What `halfway compare` reports of an image against a reference of the same size:
/// relMSE, RMSE, each channel's mean in both, and the image's non-finite values.
pub fn comparison_report(image: &[[f32; 3]], reference: &[[f32; 3]]) -> String {
    let mean = |v: &[[f32; 3]]| {
        let mut m = [0f64; 3];
        for p in v {
            for c in 0..3 {
                m[c] += p[c] as f64 / v.len() as f64;
            }
        }
        m
    };
    let (ma, mb) = (mean(image), mean(reference));
    let nonfinite = image.iter().flatten().filter(|v| !v.is_finite()).count();
    let mut out = format!("relMSE {:.6}\n", rel_mse(image, reference));
    out += &format!("RMSE   {:.6}\n", rmse(image, reference));
    out += &format!(
        "mean   [{:.5}, {:.5}, {:.5}] (reference [{:.5}, {:.5}, {:.5}])\n",
        ma[0], ma[1], ma[2], mb[0], mb[1], mb[2]
    );
    out += &format!("non-finite values {nonfinite}\n");
    out += &format!(
        "largest relative difference {:.3e}\n",
        largest_relative_difference(image, reference)
    );
    out
}

/// The largest |x − ref| / |ref| over pixels and channels (infinite where the
/// reference is 0 and the image is not): how far apart two renders of the same
/// samples are (a split render's merge against the single render, say).
pub fn largest_relative_difference(image: &[[f32; 3]], reference: &[[f32; 3]]) -> f64 {
    let mut worst = 0.0f64;
    for (a, b) in image.iter().zip(reference) {
        for c in 0..3 {
            let (x, r) = (a[c] as f64, b[c] as f64);
            if x != r {
                worst = worst.max((x - r).abs() / r.abs());
            }
        }
    }
    worst
}

/// relMSE of the references: mean over pixels and channels of (x − ref)² / (ref² + 0.01).
pub fn rel_mse(image: &[[f32; 3]], reference: &[[f32; 3]]) -> f64 {
    assert_eq!(image.len(), reference.len());
    let mut sum = 0.0f64;
    for (a, b) in image.iter().zip(reference) {
        for c in 0..3 {
            let d = a[c] as f64 - b[c] as f64;
            sum += d * d / (b[c] as f64 * b[c] as f64 + 0.01);
        }
    }
    sum / (3 * image.len().max(1)) as f64
}

pub fn rmse(image: &[[f32; 3]], reference: &[[f32; 3]]) -> f64 {
    let mut sum = 0.0f64;
    for (a, b) in image.iter().zip(reference) {
        for c in 0..3 {
            let d = a[c] as f64 - b[c] as f64;
            sum += d * d;
        }
    }
    (sum / (3 * image.len().max(1)) as f64).sqrt()
}

/// A small deterministic stream of uniform numbers in [0, 1) for the sampling
/// routines' tests (a 64-bit LCG, its top 24 bits).
#[cfg(test)]
pub(crate) fn test_rng(seed: u64) -> impl FnMut() -> f32 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 40) as f32) / (1u64 << 24) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi_square_sf_matches_tables() {
        // Critical values: P(χ²_k > x) = 0.05.
        assert!((chi_square_sf(3.841, 1.0) - 0.05).abs() < 1e-3);
        assert!((chi_square_sf(18.307, 10.0) - 0.05).abs() < 1e-3);
        assert!((chi_square_sf(124.342, 100.0) - 0.05).abs() < 1e-3);
        assert!((chi_square_sf(10.0, 10.0) - 0.4405).abs() < 1e-3);
    }

    #[test]
    fn chi_square_rejects_a_wrong_distribution() {
        let obs = [1200.0, 800.0, 1000.0, 1000.0];
        let exp = [1000.0; 4];
        assert!(chi_square_test(&obs, &exp, 5.0) < 1e-6);
        let obs = [1010.0, 990.0, 1003.0, 997.0];
        assert!(chi_square_test(&obs, &exp, 5.0) > 0.5);
    }

    #[test]
    fn student_t_matches_tables() {
        assert!((student_t_quantile(0.05, 1.0) - 12.706).abs() < 0.01);
        assert!((student_t_quantile(0.05, 7.0) - 2.365).abs() < 0.005);
        assert!((student_t_quantile(0.001, 15.0) - 4.073).abs() < 0.01);
        assert!((student_t_quantile(0.05, 1000.0) - 1.962).abs() < 0.005);
    }

    #[test]
    fn rel_mse_of_known_images() {
        let a = [[1.0, 1.0, 1.0]];
        let b = [[0.0, 0.0, 0.0]];
        assert!((rel_mse(&a, &b) - 100.0).abs() < 1e-9);
        assert_eq!(rel_mse(&a, &a), 0.0);
    }
}
