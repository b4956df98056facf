use super::*;
use crate::rng::rng_from_seed;

/// A fixed "upstream gradient" c: the loss is sum(c * y), so dL/dy = c.
fn weights(rows: usize, cols: usize, salt: usize) -> Array2<f32> {
    Array2::from_shape_fn((rows, cols), |(i, j)| ((i * 7 + j * 3 + salt) % 5) as f32 * 0.3 - 0.6)
}

fn dot(a: &Array2<f32>, c: &Array2<f32>) -> f64 {
    a.iter().zip(c.iter()).map(|(&x, &y)| f64::from(x) * f64::from(y)).sum()
}

fn close(an: f64, fd: f64, what: &str) {
    assert!(
        (an - fd).abs() < 3e-3 * (1.0 + fd.abs()),
        "{what}: analytic {an} vs fd {fd}"
    );
}

/// Central differences of `loss` in every coordinate of `v`.
fn fd_each(v: &mut [f32], h: f32, mut loss: impl FnMut(&[f32]) -> f64) -> Vec<f64> {
    (0..v.len())
        .map(|i| {
            let o = v[i];
            v[i] = o + h;
            let lp = loss(v);
            v[i] = o - h;
            let lm = loss(v);
            v[i] = o;
            (lp - lm) / (2.0 * f64::from(h))
        })
        .collect()
}

#[test]
fn gru_layer_matches_finite_differences() {
    let (rows, n_in, hid) = (4, 3, 5);
    let mut off = 0;
    let gru = Gru::alloc(&mut off, n_in, hid);
    assert_eq!(off, gru.n_params());
    let mut rng = rng_from_seed(2);
    // Larger weights than DIAL's init, so every gate is exercised away from 1/2.
    let p: Vec<f32> = (0..off).map(|_| rng.random_range(-0.8..0.8)).collect();
    let x0 = Array2::from_shape_fn((rows, n_in), |(i, j)| (i as f32 - 1.5) * 0.6 + j as f32 * 0.3);
    let h0 = Array2::from_shape_fn((rows, hid), |(i, j)| ((i + 2 * j) % 5) as f32 * 0.4 - 0.8);
    let c = weights(rows, hid, 1);
    let run = |p: &[f32], x: &Array2<f32>, h: &Array2<f32>| -> f64 {
        let mut cache = GruCache::new(rows, n_in, hid);
        cache.x.assign(x);
        cache.h.assign(h);
        gru.forward(p, &mut cache, &mut GruScratch::new(rows, hid));
        dot(&cache.h_new, &c)
    };
    let mut cache = GruCache::new(rows, n_in, hid);
    cache.x.assign(&x0);
    cache.h.assign(&h0);
    let mut scratch = GruScratch::new(rows, hid);
    gru.forward(&p, &mut cache, &mut scratch);
    let mut g = vec![0.0; off];
    let (mut dx, mut dh) = (Array2::zeros((rows, n_in)), Array2::zeros((rows, hid)));
    gru.backward(&p, &cache, c.view(), &mut g, &mut scratch, (Some(&mut dx), &mut dh));

    let fd = fd_each(&mut p.clone(), 1e-2, |q| run(q, &x0, &h0));
    for (i, (&an, f)) in g.iter().zip(fd).enumerate() {
        close(f64::from(an), f, &format!("param {i}"));
    }
    let mut xs = x0.clone().into_raw_vec_and_offset().0;
    let fdx = fd_each(&mut xs, 1e-2, |v| {
        run(&p, &Array2::from_shape_vec((rows, n_in), v.to_vec()).unwrap(), &h0)
    });
    for (i, (&an, f)) in dx.iter().zip(fdx).enumerate() {
        close(f64::from(an), f, &format!("x {i}"));
    }
    let mut hs = h0.clone().into_raw_vec_and_offset().0;
    let fdh = fd_each(&mut hs, 1e-2, |v| {
        run(&p, &x0, &Array2::from_shape_vec((rows, hid), v.to_vec()).unwrap())
    });
    for (i, (&an, f)) in dh.iter().zip(fdh).enumerate() {
        close(f64::from(an), f, &format!("h {i}"));
    }
}

#[test]
fn message_norm_matches_finite_differences_per_group() {
    let mut off = 0;
    let norm = MessageNorm::alloc(&mut off);
    let mut p = vec![1.3, -0.4];
    let m = vec![0.1, 0.9, 0.5, 0.3, 0.5, 0.5, 0.95, 0.05];
    let c = [0.3, -0.2, 0.5, 0.1, -0.7, 0.2, 0.4, -0.1];
    let run = |p: &[f32], m: &[f32]| -> f64 {
        let (mut xh, mut is, mut y) = (vec![0.0; 8], Vec::new(), vec![0.0; 8]);
        norm.forward(p, m, 4, &mut xh, &mut is, &mut y);
        y.iter().zip(c).map(|(&a, b)| f64::from(a) * f64::from(b)).sum()
    };
    let (mut xh, mut is, mut y) = (vec![0.0; 8], Vec::new(), vec![0.0; 8]);
    norm.forward(&p, &m, 4, &mut xh, &mut is, &mut y);
    assert_eq!(is.len(), 2);
    // Each group is normalised on its own: mean 0, variance 1 before the affine map.
    for grp in xh.chunks(4) {
        let mean: f32 = grp.iter().sum::<f32>() / 4.0;
        let var: f32 = grp.iter().map(|v| v * v).sum::<f32>() / 4.0;
        assert!(mean.abs() < 1e-5 && (var - 1.0).abs() < 1e-3, "{grp:?}");
    }
    let (mut g, mut dm) = (vec![0.0; 2], vec![0.0; 8]);
    norm.backward(&p, (&xh, &is, 4), &c, &mut g, &mut dm);
    let fdm = fd_each(&mut m.clone(), 1e-3, |v| run(&p, v));
    for (i, (&an, f)) in dm.iter().zip(fdm).enumerate() {
        close(f64::from(an), f, &format!("m {i}"));
    }
    let fdp = fd_each(&mut p, 1e-3, |q| run(q, &m));
    for (i, (&an, f)) in g.iter().zip(fdp).enumerate() {
        close(f64::from(an), f, &format!("param {i}"));
    }
}

/// The parameter count of DIAL's network: its shapes with H = 128.
#[test]
fn dials_switch_network_has_its_parameter_count() {
    for (agents, count) in [(3, 216_453), (4, 216_581)] {
        let spec = RecurrentSpec {
            observations: 2,
            agents,
            previous: 4,
            hidden: 128,
            layers: 2,
            outputs: 3,
        };
        assert_eq!(
            RecurrentNet::new(spec, &mut rng_from_seed(0)).unwrap().n_params(),
            count
        );
    }
}

struct Days {
    obs: Vec<Vec<usize>>,
    agent: Vec<usize>,
    previous: Vec<Vec<usize>>,
    message: Vec<Vec<f32>>,
    c: Vec<Array2<f32>>,
}

fn days(rows: usize, t: usize) -> Days {
    Days {
        obs: (0..t).map(|d| (0..rows).map(|r| (r + d) % 2).collect()).collect(),
        agent: (0..rows).map(|r| r / 2).collect(),
        previous: (0..t)
            .map(|d| (0..rows).map(|r| if d == 0 { 0 } else { 1 + (r + d) % 2 }).collect())
            .collect(),
        message: (0..t)
            .map(|d| (0..rows).map(|r| ((r * 3 + d * 5) % 7) as f32 / 7.0).collect())
            .collect(),
        c: (0..t).map(|d| weights(rows, 3, d)).collect(),
    }
}

/// The loss sum_t sum(c_t * out_t) of a whole sequence, and the ReLU pattern.
#[allow(clippy::needless_range_loop)]
fn sequence(net: &RecurrentNet, d: &Days, messages: &[Vec<f32>]) -> (f64, Vec<bool>, Vec<StepCache>) {
    let rows = d.agent.len();
    let mut state = RecurrentState::zeros(net.spec(), rows);
    let mut scratch = RecurrentScratch::new(net.spec(), rows);
    let (mut loss, mut pattern, mut caches) = (0.0, Vec::new(), Vec::new());
    for t in 0..d.c.len() {
        let mut cache = StepCache::new(net.spec(), rows);
        let inp = RecurrentInput {
            obs: &d.obs[t],
            agent: &d.agent,
            previous: &d.previous[t],
            message: &messages[t],
            group: 2,
        };
        net.step(inp, &mut state, &mut cache, &mut scratch);
        loss += dot(&cache.out, &d.c[t]);
        pattern.extend(cache.msg_pre.iter().chain(cache.head_pre.iter()).map(|&v| v > 0.0));
        caches.push(cache);
    }
    (loss, pattern, caches)
}

/// Backpropagation through time over three days, against finite differences:
/// every parameter, and each day's incoming messages.
#[test]
#[allow(clippy::needless_range_loop)]
fn recurrent_net_backpropagates_through_time() {
    let spec = RecurrentSpec {
        observations: 2,
        agents: 3,
        previous: 4,
        hidden: 6,
        layers: 2,
        outputs: 3,
    };
    let (rows, t) = (6, 3);
    let mut net = RecurrentNet::new(spec, &mut rng_from_seed(4)).unwrap();
    // Weights far larger than DIAL's GRU init, so the recurrent paths carry
    // gradients a finite difference can see.
    let mut rng = rng_from_seed(9);
    for v in &mut net.params {
        *v = rng.random_range(-0.7..0.7);
    }
    let d = days(rows, t);
    let (_, base, caches) = sequence(&net, &d, &d.message);
    let mut g = net.zero_grad();
    let mut d_state = RecurrentState::zeros(&spec, rows);
    let mut scratch = RecurrentScratch::new(&spec, rows);
    let mut d_msgs = vec![vec![0.0; rows]; t];
    for day in (0..t).rev() {
        net.backward(
            &caches[day],
            d.c[day].view(),
            &mut d_state,
            &mut g,
            &mut scratch,
            &mut d_msgs[day],
        );
    }
    let (mut checked, mut skipped) = (0, 0);
    let h = 1e-2f32;
    for i in 0..net.n_params() {
        let o = net.params[i];
        net.params[i] = o + h;
        let (lp, pp, _) = sequence(&net, &d, &d.message);
        net.params[i] = o - h;
        let (lm, pm, _) = sequence(&net, &d, &d.message);
        net.params[i] = o;
        if pp != base || pm != base {
            skipped += 1;
            continue;
        }
        close(f64::from(g[i]), (lp - lm) / (2.0 * f64::from(h)), &format!("param {i}"));
        checked += 1;
    }
    assert!(skipped * 10 <= checked, "{skipped} skipped of {checked}");
    for day in 0..t {
        for r in 0..rows {
            let mut m = d.message.clone();
            m[day][r] += 1e-2;
            let (lp, _, _) = sequence(&net, &d, &m);
            m[day][r] -= 2e-2;
            let (lm, _, _) = sequence(&net, &d, &m);
            close(
                f64::from(d_msgs[day][r]),
                (lp - lm) / 2e-2,
                &format!("message day {day} row {r}"),
            );
        }
    }
}

/// The activations without a library call against the library's, over the
/// range a network meets: relative error of e^x below 4e-7, absolute error of
/// sigmoid and tanh below 2e-7; and the same bits in the SIMD and the plain build.
#[test]
fn fast_activations_match_the_library() {
    let xs: Vec<f32> = (-4000..=4000).map(|i| i as f32 * 0.01).collect();
    for &x in &xs {
        let e = f64::from(x).exp();
        assert!(((f64::from(exp_f32(x)) - e) / e).abs() < 4e-7, "exp({x})");
        let s = 1.0 / (1.0 + (-f64::from(x)).exp());
        assert!((f64::from(sigmoid_f32(x)) - s).abs() < 2e-7, "sigmoid({x})");
        assert!((f64::from(tanh_f32(x)) - f64::from(x).tanh()).abs() < 2e-7, "tanh({x})");
    }
    assert_eq!(sigmoid_f32(-200.0), 1.0 / (1.0 + exp_f32(87.0)));
    assert!(tanh_f32(100.0) == 1.0 && tanh_f32(-100.0) == -1.0);
    let mut simd = xs.clone();
    super::super::dispatch_simd(|| simd.iter_mut().for_each(|v| *v = tanh_f32(*v)));
    let plain: Vec<f32> = xs.iter().map(|&v| tanh_f32(v)).collect();
    assert_eq!(simd, plain);
}

/// e^x's 2^n from the rounded sum's bits is the float-to-int conversion's
/// 2^n: the same bits as the form with `n as i32` (the one every published
/// run was trained with) on every 61st bit pattern of all 2^32 (the full
/// range was compared once), infinities and NaNs included.
#[test]
fn exp_from_bits_is_the_conversions_exp() {
    fn with_conversion(x: f32) -> f32 {
        const LOG2E: f32 = std::f32::consts::LOG2_E;
        const LN2_HI: f32 = 0.693_359_4;
        const LN2_LO: f32 = -2.121_944_4e-4;
        const ROUND: f32 = 12_582_912.0;
        let x = x.clamp(-87.0, 87.0);
        let n = (x * LOG2E + ROUND) - ROUND;
        let r = (x - n * LN2_HI) - n * LN2_LO;
        let p =
            1.0 + r * (1.0 + r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
        p * f32::from_bits(((n as i32 + 127) as u32) << 23)
    }
    let mut checked = 0u64;
    for b in (0..=u32::MAX)
        .step_by(61)
        .chain([0x7f80_0000, 0xff80_0000, 0x7fc0_0000])
    {
        let x = f32::from_bits(b);
        let (new, old) = (exp_f32(x), with_conversion(x));
        assert!(
            new.to_bits() == old.to_bits() || (new.is_nan() && old.is_nan()),
            "exp({x:e}) = {new:e}, with the conversion {old:e}"
        );
        checked += 1;
    }
    assert!(checked > 70_000_000);
}
