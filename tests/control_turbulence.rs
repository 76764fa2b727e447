//! Statistical tests of the Dryden generator (MIL-F-8785C, exact
//! discretisation) at the paper's flight condition: 240 m/s, L = 533.4 m, so
//! the correlation time is τ = L/V = 2.22 s and the break frequency
//! f_b = V/(2π L) = 0.0716 Hz.
//!
//! Each record spans 2000 τ (1500 τ at 0.001 s, to stay cheap in debug builds). Per axis: the sample standard deviation within
//! 5 % of σ, and the Welch PSD (Hann, 50 % overlap, segments of 40 τ)
//! within 1.5 dB of the analytic spectrum in every band over the decade
//! f_b/√10 .. f_b·√10 (19 DFT bins, 0.0225-0.225 Hz, in bands of 3). The same for time
//! steps of 0.001, 0.01 and 0.05 s, which catches the √(π/Δt) noise-scaling
//! pitfall (it would be off by orders of magnitude).

use aar_hil::control::turbulence::{Component, Dryden, DrydenParams, psd_hz};

const V: f64 = 240.0;
const L: f64 = 533.4;
const SIGMA: f64 = 2.6;

/// A record of `n` samples of the three axes.
fn record(dt: f64, n: usize, seed: u64) -> [Vec<f64>; 3] {
    record_with(dt, n, seed, L)
}

fn record_with(dt: f64, n: usize, seed: u64, l_m: f64) -> [Vec<f64>; 3] {
    let mut g = Dryden::new(&DrydenParams::isotropic(SIGMA, l_m, V), dt, seed).unwrap();
    let mut out = [Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n)];
    for _ in 0..n {
        let v = g.next_mps();
        for k in 0..3 {
            out[k].push(v[k]);
        }
    }
    out
}

/// One-sided Welch PSD at DFT bins `bins` of segments of `nseg` samples.
fn welch(x: &[f64], dt: f64, nseg: usize, bins: &[usize]) -> Vec<f64> {
    let window: Vec<f64> =
        (0..nseg).map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / nseg as f64).cos()).collect();
    let wss: f64 = window.iter().map(|w| w * w).sum();
    let coeffs: Vec<f64> =
        bins.iter().map(|&k| 2.0 * (std::f64::consts::TAU * k as f64 / nseg as f64).cos()).collect();
    let mut acc = vec![0.0; bins.len()];
    let mut segments = 0;
    let mut start = 0;
    while start + nseg <= x.len() {
        let seg = &x[start..start + nseg];
        let mean = seg.iter().sum::<f64>() / nseg as f64;
        for (b, &c) in coeffs.iter().enumerate() {
            // Goertzel: |X_k|² = s1² + s2² − c s1 s2.
            let (mut s1, mut s2) = (0.0f64, 0.0f64);
            for (xi, wi) in seg.iter().zip(&window) {
                let s = (xi - mean) * wi + c * s1 - s2;
                s2 = s1;
                s1 = s;
            }
            acc[b] += s1 * s1 + s2 * s2 - c * s1 * s2;
        }
        segments += 1;
        start += nseg / 2;
    }
    acc.iter().map(|p| 2.0 * p * dt / wss / segments as f64).collect()
}

/// Per axis: (σ ratio, worst band PSD error in dB) of a record generated
/// with scale length `l_gen_m`, judged against the spectrum for L.
fn statistics(dt: f64, seed: u64, n_tau: f64, l_gen_m: f64) -> Vec<(f64, f64)> {
    let tau = L / V;
    let n = (n_tau * tau / dt).ceil() as usize;
    let x = record_with(dt, n, seed, l_gen_m);
    let mut out = Vec::new();
    let nseg = (40.0 * tau / dt).round() as usize;
    let t_seg = nseg as f64 * dt;
    let f_b = V / (std::f64::consts::TAU * L);
    let (f_lo, f_hi) = (f_b / 10f64.sqrt(), f_b * 10f64.sqrt());
    let bins: Vec<usize> = (1..)
        .take_while(|&k| k as f64 / t_seg <= f_hi)
        .filter(|&k| k as f64 / t_seg >= 0.99 * f_lo)
        .collect();
    assert!(bins.len() >= 12, "{} bins", bins.len());
    let comps = [Component::U, Component::VW, Component::VW];
    for axis in 0..3 {
        let s = &x[axis];
        let mean = s.iter().sum::<f64>() / n as f64;
        let sd = (s.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        let ratio = sd / SIGMA;
        let est = welch(s, dt, nseg, &bins);
        let mut worst_db: f64 = 0.0;
        for band in bins.chunks(3).zip(est.chunks(3)) {
            let (b, e) = band;
            let theory: f64 = b.iter().map(|&k| psd_hz(comps[axis], SIGMA, L, V, k as f64 / t_seg)).sum();
            let measured: f64 = e.iter().sum();
            let db = 10.0 * (measured / theory).log10();
            if db.abs() > worst_db.abs() {
                worst_db = db;
            }
        }
        eprintln!(
            "dt {dt} s, axis {}: n = {n}, sigma ratio {ratio:.4}, worst band PSD error {worst_db:+.2} dB over {:.4}-{:.4} Hz",
            ["u", "v", "w"][axis],
            bins[0] as f64 / t_seg,
            bins[bins.len() - 1] as f64 / t_seg
        );
        out.push((ratio, worst_db));
    }
    out
}

fn check_dt(dt: f64, seed: u64, n_tau: f64) {
    for (axis, (ratio, worst_db)) in statistics(dt, seed, n_tau, L).into_iter().enumerate() {
        assert!((ratio - 1.0).abs() <= 0.05, "dt {dt}, axis {axis}: sigma ratio {ratio}");
        assert!(worst_db.abs() <= 1.5, "dt {dt}, axis {axis}: PSD off by {worst_db} dB");
    }
}

#[test]
fn the_psd_check_rejects_the_scale_length_trap() {
    // Putting 8785C's L into the MIL-HDBK-1797 v/w formula is the same as
    // generating with 2L: the check must see it (low-frequency PSD x2 = +3 dB).
    let stats = statistics(0.05, 14, 2000.0, 2.0 * L);
    for (axis, (_, worst_db)) in stats.iter().enumerate() {
        assert!(worst_db.abs() > 1.5, "axis {axis}: the trap went unnoticed ({worst_db} dB)");
    }
}

#[test]
fn dryden_statistics_at_dt_0_001() {
    check_dt(0.001, 11, 1500.0);
}

#[test]
fn dryden_statistics_at_dt_0_01() {
    check_dt(0.01, 12, 2000.0);
}

#[test]
fn dryden_statistics_at_dt_0_05() {
    check_dt(0.05, 13, 2000.0);
}

#[test]
fn autocorrelation_matches_the_8785c_forms() {
    // R_u(ξ) = σ² e^(−ξ/L); R_w(ξ) = σ² (1 − ξ/(2L)) e^(−ξ/L): at ξ = L,
    // e^-1 = 0.368 and 0.184 (docs/control-constants.md).
    let dt = 0.02;
    let tau = L / V;
    let n = (1200.0 * tau / dt) as usize;
    let x = record(dt, n, 21);
    let lag = (tau / dt).round() as usize;
    for (axis, want) in [(0, (-1f64).exp()), (2, 0.5 * (-1f64).exp())] {
        let s = &x[axis];
        let var = s.iter().map(|v| v * v).sum::<f64>() / n as f64;
        let r = s.iter().zip(&s[lag..]).map(|(a, b)| a * b).sum::<f64>() / (n - lag) as f64 / var;
        eprintln!("axis {axis}: R(L/V)/sigma^2 = {r:.3} (theory {want:.3})");
        assert!((r - want).abs() < 0.05, "axis {axis}: {r} vs {want}");
    }
}

#[test]
fn same_seed_same_sequence_other_seed_differs_and_zero_sigma_is_silent() {
    let a = record(0.01, 2000, 5);
    let b = record(0.01, 2000, 5);
    let c = record(0.01, 2000, 6);
    assert_eq!(a, b, "same seed must give a bit-identical sequence");
    assert_ne!(a[2], c[2]);
    let mut off = Dryden::new(&DrydenParams::isotropic(0.0, L, V), 0.01, 5).unwrap();
    assert!((0..1000).all(|_| off.next_mps().norm() == 0.0));
}
