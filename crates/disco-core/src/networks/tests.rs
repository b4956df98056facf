use super::*;
use crate::rng::rng_from_seed;
use rand::Rng as _;

/// The parameter count a spec needs, from its shape alone: the encoder
/// (a table or a matrix of input x hidden[0]), the message matrix, the
/// first bias, then each trunk layer's weight and bias.
fn params_of(spec: &NetSpec) -> usize {
    let h0 = spec.hidden[0];
    let mut widths = spec.hidden.clone();
    let d = spec.dueling;
    let head = if d == 0 {
        widths.push(spec.out);
        0
    } else {
        let f = *spec.hidden.last().unwrap();
        (f * d + d) + (d * spec.out + spec.out) + (f * d + d) + (d + 1)
    };
    spec.input.width() * h0
        + spec.msg_in * h0
        + h0
        + widths.windows(2).map(|w| w[0] * w[1] + w[1]).sum::<usize>()
        + head
}

/// The initialisation (ndarray-rand) draws U(-b, b), b = 1/sqrt(fan_in),
/// and repeats from its seed. For the 256 x 64 embedding of the Complex
/// Matrix C-Net (fan_in 256, n = 16384): the sample mean has sd
/// b/sqrt(3n) and the mean square has mean b^2/3 and sd b^2 sqrt(4/(45n));
/// we allow 5 sd.
#[test]
fn initialisation_is_uniform_in_the_fan_in_bound_and_repeats() {
    let spec = NetSpec {
        input: InputSpec::OneHot(256),
        msg_in: 0,
        hidden: vec![64],
        out: 8,
        dueling: 0,
        model: NetModel::Dial,
    };
    let a = Net::new(spec.clone(), &mut rng_from_seed(3)).unwrap();
    let b = Net::new(spec.clone(), &mut rng_from_seed(3)).unwrap();
    let c = Net::new(spec, &mut rng_from_seed(4)).unwrap();
    assert_eq!(a.params, b.params);
    assert_ne!(a.params, c.params);
    let table = &a.params[..256 * 64];
    let bound = 1.0 / 256f64.sqrt();
    assert!(table.iter().all(|&v| f64::from(v).abs() < bound));
    let n = table.len() as f64;
    let mean = table.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    let msq = table.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>() / n;
    assert!(mean.abs() < 5.0 * bound / (3.0 * n).sqrt(), "mean {mean}");
    let want = bound * bound / 3.0;
    assert!(
        (msq - want).abs() < 5.0 * bound * bound * (4.0 / (45.0 * n)).sqrt(),
        "mean square {msq} vs {want}"
    );
}

/// RLlib's model on the Complex Matrix (the book's choices page gives the
/// sources): the parameter counts of `nn.Linear` layers of RLlib's shapes,
/// and the initialisers' documented statistics. normc(std) scales each output
/// unit's incoming weights to L2 norm std exactly, so every column's sum of
/// squares is std^2 (to float rounding) and the weights' mean square is
/// std^2 / fan_in; the standard normal draws before the scaling make the
/// sample mean's sd about sqrt(1 / (fan_in n)), 5 sd allowed. The dueling
/// head's Xavier-uniform weights lie in +-b, b = sqrt(6 / (fan_in + fan_out)),
/// with mean square b^2/3 (sd b^2 sqrt(4 / (45 n)), 5 sd allowed). Biases 0.
#[test]
fn rllib_model_has_rllibs_shapes_and_initialisers() {
    let c_spec = NetSpec {
        input: InputSpec::OneHot(256),
        msg_in: 0,
        hidden: NetModel::Rllib.hidden(vec![64]),
        out: 8,
        dueling: 0,
        model: NetModel::Rllib,
    };
    let c = Net::new(c_spec, &mut rng_from_seed(5)).unwrap();
    // Linear(256, 256), Linear(256, 256), the logits Linear(256, 8).
    assert_eq!(c.n_params(), (256 * 256 + 256) + (256 * 256 + 256) + (256 * 8 + 8));
    let a_spec = NetSpec {
        input: InputSpec::OneHot(256),
        msg_in: 32,
        hidden: NetModel::Rllib.hidden(vec![64, 64]),
        out: 2,
        dueling: 256,
        model: NetModel::Rllib,
    };
    let a = Net::new(a_spec, &mut rng_from_seed(6)).unwrap();
    // The trunk Linear(288, 256), Linear(256, 256); the dueling streams
    // Linear(256, 256) -> Linear(256, 2) and Linear(256, 256) -> Linear(256, 1).
    let trunk = (288 * 256 + 256) + (256 * 256 + 256);
    let head = (256 * 256 + 256) + (256 * 2 + 2) + (256 * 256 + 256) + (256 + 1);
    assert_eq!(a.n_params(), trunk + head);

    let p = &a.params;
    // The first layer: the observation's 256 rows and the message's 32 rows
    // are one 288 x 256 weight, each column (a unit's inputs) of norm 1.
    let first: Vec<f64> = p[..288 * 256].iter().map(|&v| f64::from(v)).collect();
    let col_norm2 =
        |w: &[f64], n_in: usize, n_out: usize, j: usize| (0..n_in).map(|i| w[i * n_out + j].powi(2)).sum::<f64>();
    for j in 0..256 {
        assert!((col_norm2(&first, 288, 256, j) - 1.0).abs() < 1e-4, "unit {j}");
    }
    let n = first.len() as f64;
    let mean = first.iter().sum::<f64>() / n;
    assert!(mean.abs() < 5.0 * (1.0 / (288.0 * n)).sqrt(), "mean {mean}");
    let msq = first.iter().map(|v| v * v).sum::<f64>() / n;
    assert!((msq - 1.0 / 288.0).abs() < 1e-6, "mean square {msq}");
    let b0 = &p[288 * 256..288 * 256 + 256];
    assert!(b0.iter().all(|&v| v == 0.0));
    // The second trunk layer, normc(1.0) with a zero bias.
    let w1: Vec<f64> = p[288 * 256 + 256..][..256 * 256]
        .iter()
        .map(|&v| f64::from(v))
        .collect();
    assert!((0..256).all(|j| (col_norm2(&w1, 256, 256, j) - 1.0).abs() < 1e-4));
    assert!(p[trunk - 256..trunk].iter().all(|&v| v == 0.0));
    // The dueling head: Xavier-uniform, zero biases.
    let adv_hidden: Vec<f64> = p[trunk..trunk + 256 * 256].iter().map(|&v| f64::from(v)).collect();
    let bound = (6.0f64 / 512.0).sqrt();
    assert!(adv_hidden.iter().all(|v| v.abs() <= bound));
    let n = adv_hidden.len() as f64;
    let msq = adv_hidden.iter().map(|v| v * v).sum::<f64>() / n;
    let want = bound * bound / 3.0;
    assert!(
        (msq - want).abs() < 5.0 * bound * bound * (4.0 / (45.0 * n)).sqrt(),
        "mean square {msq} vs {want}"
    );
    assert!(p[trunk + 256 * 256..trunk + 256 * 256 + 256].iter().all(|&v| v == 0.0));
    // The C-Net's logits layer: normc(0.01), each column of norm 0.01.
    let logits_at = 2 * (256 * 256 + 256);
    let logits: Vec<f64> = c.params[logits_at..logits_at + 256 * 8]
        .iter()
        .map(|&v| f64::from(v))
        .collect();
    assert!((0..8).all(|j| (col_norm2(&logits, 256, 8, j).sqrt() - 0.01).abs() < 1e-6));
    assert!(c.params[logits_at + 256 * 8..].iter().all(|&v| v == 0.0));
    // tanh: every hidden activation in (-1, 1), and not a ReLU's (some negative).
    let (_, cache) = c.forward(Obs::Index(vec![0, 17, 255]), None);
    let h = cache.first_hidden();
    assert!(h.iter().all(|v| v.abs() < 1.0) && h.iter().any(|&v| v < 0.0));
}

/// RLlib's model (tanh trunk, its initialisers) against finite differences,
/// plain and dueling, one-hot and dense.
#[test]
fn rllib_model_matches_finite_differences() {
    for (input, dueling) in [
        (InputSpec::OneHot(6), 0),
        (InputSpec::OneHot(6), 7),
        (InputSpec::Dense(3), 5),
    ] {
        let spec = NetSpec {
            input,
            msg_in: 3,
            hidden: vec![5, 4],
            out: 3,
            dueling,
            model: NetModel::Rllib,
        };
        let obs = match input {
            InputSpec::OneHot(_) => Obs::Index(vec![0, 3, 5, 3, 1]),
            InputSpec::Dense(w) => Obs::Dense(Array2::from_shape_fn((5, w), |(i, j)| (i + j) as f32 * 0.3 - 0.8)),
        };
        let msg = Array2::from_shape_fn((5, 3), |(i, j)| ((i + 2 * j) % 3) as f32 * 0.5);
        check_net(spec, obs, Some(msg));
    }
}

/// The AVX2 build of each element-wise kernel (taken when this CPU has
/// AVX2) and the portable build give the same bits, on values that cross
/// the flush threshold, zeros and large magnitudes.
#[test]
fn simd_and_portable_kernels_agree_bit_for_bit() {
    let mut rng = rng_from_seed(17);
    let n = 1027;
    let mut draw = |scale: f32| -> Vec<f32> {
        (0..n)
            .map(|i| match i % 7 {
                0 => 0.0,
                1 => rng.random_range(-1e-29f32..1e-29),
                _ => rng.random_range(-scale..scale),
            })
            .collect()
    };
    let (p0, g, m0, v0) = (
        draw(3.0),
        draw(50.0),
        draw(1.0),
        draw(1.0).iter().map(|x| x.abs()).collect::<Vec<_>>(),
    );
    let k = AdamStep {
        b1: 0.9,
        b2: 0.999,
        step: 1e-3 / (1.0 - 0.9f32.powi(3)),
        inv_c2s: 1.0 / (1.0 - 0.999f32.powi(3)).sqrt(),
        eps: OPT_EPS,
    };
    let (mut pa, mut ma, mut va) = (p0.clone(), m0.clone(), v0.clone());
    AdamKernel {
        k: &k,
        params: &mut pa,
        g: &g,
        m: &mut ma,
        v: &mut va,
    }
    .run();
    let (mut pb, mut mb, mut vb) = (p0.clone(), m0.clone(), v0.clone());
    dispatch_simd(AdamKernel {
        k: &k,
        params: &mut pb,
        g: &g,
        m: &mut mb,
        v: &mut vb,
    });
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!((bits(&pa), bits(&ma), bits(&va)), (bits(&pb), bits(&mb), bits(&vb)));
    assert_ne!(bits(&pa), bits(&p0), "the kernel moved the parameters");
    // The clearing kernel: the same parameters and moments, and a zero gradient.
    let (mut pc, mut mc, mut vc, mut gc) = (p0.clone(), m0.clone(), v0.clone(), g.clone());
    dispatch_simd(AdamClearingKernel {
        k: &k,
        params: &mut pc,
        g: &mut gc,
        m: &mut mc,
        v: &mut vc,
    });
    assert_eq!((bits(&pa), bits(&ma), bits(&va)), (bits(&pc), bits(&mc), bits(&vc)));
    assert!(gc.iter().all(|&x| x.to_bits() == 0), "the gradient is cleared to +0");
    let (mut pa, mut va) = (p0.clone(), v0.clone());
    RmspropKernel {
        lr: 1e-3,
        params: &mut pa,
        g: &g,
        v: &mut va,
    }
    .run();
    let (mut pb, mut vb) = (p0.clone(), v0.clone());
    dispatch_simd(RmspropKernel {
        lr: 1e-3,
        params: &mut pb,
        g: &g,
        v: &mut vb,
    });
    assert_eq!((bits(&pa), bits(&va)), (bits(&pb), bits(&vb)));
    let x = Array2::from_shape_vec((n, 1), p0.clone()).unwrap();
    let mut da = Array2::from_shape_vec((n, 1), g.clone()).unwrap();
    let mut db = da.clone();
    for (d, &xv) in da.iter_mut().zip(x.iter()) {
        *d = if xv > 0.0 { *d } else { 0.0 };
    }
    relu_backward(&mut db, &x);
    assert_eq!(bits(da.as_slice().unwrap()), bits(db.as_slice().unwrap()));
}

/// The register-blocked column sums give, bit for bit, each column's sum
/// g + row 0 + row 1 + ... in row order, on widths around the 8- and
/// 32-column blocks, and on a strided (transposed) view.
#[test]
fn column_sums_are_row_order_sums_bit_for_bit() {
    let mut rng = rng_from_seed(17);
    for (rows, cols) in [
        (1, 1),
        (3, 7),
        (160, 8),
        (5, 31),
        (160, 32),
        (9, 33),
        (160, 64),
        (7, 70),
        (96, 384),
    ] {
        let d = Array2::from_shape_fn((rows, cols), |_| {
            rng.random_range(-3.0f32..3.0) * 10f32.powi(rng.random_range(-4..4))
        });
        let g0: Vec<f32> = (0..cols).map(|_| rng.random_range(-1.0f32..1.0)).collect();
        let want: Vec<u32> = (0..cols)
            .map(|j| (0..rows).fold(g0[j], |acc, r| acc + d[[r, j]]).to_bits())
            .collect();
        let dt = d.t().to_owned();
        for (view, layout) in [(d.view(), "contiguous"), (dt.t(), "strided")] {
            let mut g = g0.clone();
            add_column_sums(&mut g, view);
            let got: Vec<u32> = g.iter().map(|v| v.to_bits()).collect();
            assert_eq!(got, want, "{rows} x {cols} {layout}");
        }
    }
}

/// The ReLU's backward mask keeps d where x > 0 and writes +0.0 elsewhere,
/// for x = -0, +0, NaN, +-inf and negative d, on every length around the
/// 8-lane vectors (the tail is scalar), bit for bit against the select.
#[test]
fn relu_mask_is_the_select_bit_for_bit() {
    let xs = [
        1.5,
        -0.0,
        0.0,
        f32::NAN,
        -2.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
        1e-40,
        -1e-40,
        3.0,
    ];
    let ds = [-1.0, 2.0, -0.0, f32::NAN, 4.0, -5.0, 6.0, -7.0, 8.0, -9.0, 1e-39];
    for n in [0, 1, 7, 8, 9, 16, 23, 41] {
        let x: Vec<f32> = (0..n).map(|i| xs[i % xs.len()]).collect();
        let d0: Vec<f32> = (0..n).map(|i| ds[(i * 3) % ds.len()]).collect();
        let want: Vec<u32> = d0
            .iter()
            .zip(&x)
            .map(|(&d, &x)| if x > 0.0 { d } else { 0.0 }.to_bits())
            .collect();
        let mut d = d0.clone();
        relu_mask(&mut d, &x);
        assert_eq!(d.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), want, "length {n}");
    }
}

/// A scalar loss of the network output with a known gradient: L = sum(out * c).
fn loss_and_grad(net: &Net, obs: &Obs, msg: &Option<Array2<f32>>, c: &Array2<f32>) -> f64 {
    let out = net.predict(obs.clone(), msg.clone());
    out.iter()
        .zip(c.iter())
        .map(|(&o, &ci)| f64::from(o) * f64::from(ci))
        .sum()
}

// Parameters are perturbed in place by index.
#[allow(clippy::needless_range_loop)]
fn check_net(spec: NetSpec, obs: Obs, msg: Option<Array2<f32>>) {
    let mut rng = rng_from_seed(1);
    let mut net = Net::new(spec.clone(), &mut rng).unwrap();
    let rows = obs.rows();
    let c = Array2::from_shape_fn((rows, spec.out), |(i, j)| ((i * 7 + j * 3) % 5) as f32 * 0.3 - 0.6);
    let (_, cache) = net.forward(obs.clone(), msg.clone());
    let mut g = net.zero_grad();
    let dmsg = net.backward(&cache, c.view(), &mut g, true);
    // Which ReLUs are on: a perturbation that switches one crosses a kink, where a
    // finite difference is not a derivative; such parameters are skipped (and counted).
    let pattern = |net: &Net| -> Vec<bool> {
        let (_, cache) = net.forward(obs.clone(), msg.clone());
        let head = cache.head.iter().flat_map(|h| [&h.adv, &h.val]);
        cache
            .acts
            .iter()
            .chain(head)
            .flat_map(|a| a.iter().map(|&v| v > 0.0).collect::<Vec<_>>())
            .collect()
    };
    let base = pattern(&net);
    let h = 2e-3f32;
    let (mut checked, mut skipped) = (0, 0);
    for i in 0..net.n_params() {
        let orig = net.params[i];
        net.params[i] = orig + h;
        let lp = loss_and_grad(&net, &obs, &msg, &c);
        let kink = pattern(&net) != base;
        net.params[i] = orig - h;
        let lm = loss_and_grad(&net, &obs, &msg, &c);
        let kink = kink || pattern(&net) != base;
        net.params[i] = orig;
        if kink {
            skipped += 1;
            continue;
        }
        let fd = (lp - lm) / (2.0 * f64::from(h));
        let an = f64::from(g[i]);
        assert!(
            (fd - an).abs() < 2e-3 * (1.0 + fd.abs()),
            "param {i}: analytic {an} vs fd {fd}"
        );
        checked += 1;
    }
    assert!(
        skipped * 10 <= net.n_params(),
        "{skipped} of {} parameters sit on a kink",
        net.n_params()
    );
    assert!(checked > 0);
    assert_eq!(net.n_params(), params_of(&spec), "{spec:?}");
    if let Some(m) = msg {
        let dmsg = dmsg.expect("message gradient");
        let mut mm = m.clone();
        for r in 0..m.nrows() {
            for cidx in 0..m.ncols() {
                let orig = mm[[r, cidx]];
                mm[[r, cidx]] = orig + h;
                let lp = loss_and_grad(&net, &obs, &Some(mm.clone()), &c);
                mm[[r, cidx]] = orig - h;
                let lm = loss_and_grad(&net, &obs, &Some(mm.clone()), &c);
                mm[[r, cidx]] = orig;
                let fd = (lp - lm) / (2.0 * f64::from(h));
                let an = f64::from(dmsg[[r, cidx]]);
                assert!(
                    (fd - an).abs() < 2e-3 * (1.0 + fd.abs()),
                    "msg ({r},{cidx}): {an} vs {fd}"
                );
            }
        }
    }
}

/// A cache reused across batches of other sizes and contents gives the
/// bits a fresh cache gives (outputs, parameter gradients, dL/dmsg): no
/// stale buffer leaks into a pass. Plain, dueling and dense networks.
#[test]
fn reused_caches_give_the_bits_of_fresh_ones() {
    let specs = [
        (InputSpec::OneHot(6), 4, vec![5, 4], 0),
        (InputSpec::OneHot(6), 3, vec![5], 7),
        (InputSpec::Dense(3), 0, vec![6, 6], 0),
    ];
    for (input, msg_in, hidden, dueling) in specs {
        let spec = NetSpec {
            input,
            msg_in,
            hidden,
            out: 3,
            dueling,
            model: NetModel::Dial,
        };
        let net = Net::new(spec.clone(), &mut rng_from_seed(2)).unwrap();
        let batch = |rows: usize, salt: usize| {
            let obs = match input {
                InputSpec::OneHot(n) => Obs::Index((0..rows).map(|r| (r * 5 + salt) % n).collect()),
                InputSpec::Dense(w) => Obs::Dense(Array2::from_shape_fn((rows, w), |(i, j)| {
                    ((i + j + salt) % 4) as f32 - 1.5
                })),
            };
            let msg =
                (msg_in > 0).then(|| Array2::from_shape_fn((rows, msg_in), |(i, j)| ((i * j + salt) % 3) as f32 * 0.4));
            let dout = Array2::from_shape_fn((rows, 3), |(i, j)| ((i + 2 * j + salt) % 5) as f32 * 0.2 - 0.4);
            (obs, msg, dout)
        };
        let pass = |cache: &mut NetCache, (obs, msg, dout): &(Obs, Option<Array2<f32>>, Array2<f32>)| {
            let out = net
                .forward_in(obs.as_ref(), msg.as_ref().map(|m| m.view()), cache)
                .clone();
            let mut g = net.zero_grad();
            let dmsg = net.backward_in(cache, dout.view(), &mut g, true).cloned();
            (out, g, dmsg)
        };
        let (a, b) = (batch(7, 0), batch(4, 1));
        let fresh = pass(&mut NetCache::default(), &a);
        let mut reused = NetCache::default();
        pass(&mut reused, &b);
        pass(&mut reused, &a);
        assert_eq!(pass(&mut reused, &a), fresh, "{spec:?}");
        assert_ne!(pass(&mut reused, &b).0, fresh.0);
    }
}

#[test]
fn two_input_net_with_one_hot_observations_matches_finite_differences() {
    let spec = NetSpec {
        input: InputSpec::OneHot(6),
        msg_in: 4,
        hidden: vec![5, 4],
        out: 2,
        dueling: 0,
        model: NetModel::Dial,
    };
    let obs = Obs::Index(vec![0, 3, 5, 3, 1]);
    let msg = Array2::from_shape_fn((5, 4), |(i, j)| ((i + 2 * j) % 3) as f32 * 0.5);
    check_net(spec, obs, Some(msg));
}

/// The dueling head's backward (both streams, the mean-advantage
/// subtraction) and the trunk below it, against finite differences.
#[test]
fn dueling_net_matches_finite_differences() {
    for hidden in [vec![5], vec![5, 4]] {
        let spec = NetSpec {
            input: InputSpec::OneHot(6),
            msg_in: 3,
            hidden,
            out: 3,
            dueling: 7,
            model: NetModel::Dial,
        };
        let obs = Obs::Index(vec![0, 3, 5, 3, 1]);
        let msg = Array2::from_shape_fn((5, 3), |(i, j)| ((i + 2 * j) % 3) as f32 * 0.5);
        check_net(spec, obs, Some(msg));
    }
}

/// backward_to_first is the adjoint of forward_from_first: dL/dz against
/// finite differences of sum(dout * out) in z, with and without a dueling head,
/// ReLU and tanh.
#[test]
fn backward_to_the_first_preactivation_matches_finite_differences() {
    // Ours (ReLU) and RLlib's model (tanh) alike.
    for (hidden, dueling, model) in [
        (vec![5, 4], 0, NetModel::Dial),
        (vec![5], 6, NetModel::Dial),
        (vec![5, 4], 3, NetModel::Dial),
        (vec![5, 4], 3, NetModel::Rllib),
    ] {
        let spec = NetSpec {
            input: InputSpec::OneHot(4),
            msg_in: 2,
            hidden,
            out: 3,
            dueling,
            model,
        };
        let net = Net::new(spec, &mut rng_from_seed(4)).unwrap();
        let z = Array2::from_shape_fn((3, 5), |(i, j)| (i as f32 - 1.0) * 0.7 + j as f32 * 0.31 - 0.6);
        let dout = Array2::from_shape_fn((3, 3), |(i, j)| 0.5 - (i * 3 + j) as f32 * 0.13);
        let dz = net.backward_to_first(z.clone(), |out| {
            assert_eq!(out, &net.forward_from_first(z.clone()));
            dout.clone()
        });
        let f = |z: Array2<f32>| f64::from((net.forward_from_first(z) * &dout).sum());
        for i in 0..3 {
            for j in 0..5 {
                let h = 1e-3;
                let (mut up, mut down) = (z.clone(), z.clone());
                up[[i, j]] += h;
                down[[i, j]] -= h;
                let fd = (f(up) - f(down)) / (2.0 * f64::from(h));
                assert!(
                    (fd - f64::from(dz[[i, j]])).abs() < 2e-3,
                    "({i}, {j}): {} vs {fd}",
                    dz[[i, j]]
                );
            }
        }
    }
}

/// The first layer is linear in the message: the output from
/// first_preactivation(message 0) + m W_m is the forward at m, for
/// one-hot and dense inputs, with and without a dueling head.
#[test]
fn forward_from_the_first_preactivation_is_the_forward() {
    for (input, dueling) in [(InputSpec::OneHot(6), 0), (InputSpec::Dense(4), 7)] {
        let spec = NetSpec {
            input,
            msg_in: 3,
            hidden: vec![5, 4],
            out: 2,
            dueling,
            model: NetModel::Dial,
        };
        let net = Net::new(spec, &mut rng_from_seed(9)).unwrap();
        let obs = match input {
            InputSpec::OneHot(_) => Obs::Index(vec![0, 3, 5, 1]),
            InputSpec::Dense(_) => Obs::Dense(Array2::from_shape_fn((4, 4), |(i, j)| i as f32 * 0.3 - j as f32)),
        };
        let msg = Array2::from_shape_fn((4, 3), |(i, j)| ((i + j) % 2) as f32);
        let want = net.predict(obs.clone(), Some(msg.clone()));
        let z = net.first_preactivation(obs, Some(Array2::zeros((4, 3)))) + msg.dot(&net.message_weights().unwrap());
        let got = net.forward_from_first(z);
        for (a, b) in want.iter().zip(got.iter()) {
            assert!((a - b).abs() < 1e-5, "{want} vs {got}");
        }
    }
}

/// Q = V + A - mean(A): the advantage stream's output alone, read off with
/// the value stream's output layer zeroed, has a row mean of 0 in Q; and
/// adding a constant to every advantage (the output bias) changes no Q.
#[test]
fn dueling_head_subtracts_the_mean_advantage() {
    let spec = NetSpec {
        input: InputSpec::Dense(2),
        msg_in: 0,
        hidden: vec![4],
        out: 3,
        dueling: 5,
        model: NetModel::Dial,
    };
    let mut net = Net::new(spec, &mut rng_from_seed(3)).unwrap();
    let x = Obs::Dense(Array2::from_shape_fn((4, 2), |(i, j)| i as f32 - j as f32 * 0.5));
    let d = net.dueling.unwrap();
    let vo = d.val_out;
    for i in vo.w..vo.w + vo.n_in + 1 {
        net.params[i] = 0.0;
    }
    let q = net.predict(x.clone(), None);
    for row in q.rows() {
        assert!(row.sum().abs() < 1e-5, "{row}");
    }
    let b = d.adv_out.b.unwrap();
    let before = net.predict(x.clone(), None);
    for i in b..b + 3 {
        net.params[i] += 1.5;
    }
    let after = net.predict(x, None);
    for (a, b) in before.iter().zip(after.iter()) {
        assert!((a - b).abs() < 1e-5);
    }
}

#[test]
fn dense_net_without_messages_matches_finite_differences() {
    let spec = NetSpec {
        input: InputSpec::Dense(3),
        msg_in: 0,
        hidden: vec![6],
        out: 3,
        dueling: 0,
        model: NetModel::Dial,
    };
    let obs = Obs::Dense(Array2::from_shape_fn((4, 3), |(i, j)| {
        (i as f32 - 1.5) * 0.7 + j as f32 * 0.2
    }));
    check_net(spec, obs, None);
}

#[test]
fn linear_layer_gradients_match_finite_differences() {
    let mut off = 0;
    let l = Linear::alloc(&mut off, 3, 2, true);
    let mut rng = rng_from_seed(4);
    let mut p: Vec<f32> = (0..off).map(|_| rng.random_range(-1.0..1.0)).collect();
    let x = Array2::from_shape_fn((4, 3), |(i, j)| (i * 3 + j) as f32 * 0.1 - 0.5);
    let c = Array2::from_shape_fn((4, 2), |(i, j)| (i + j) as f32 * 0.25 - 0.4);
    let loss = |p: &[f32], x: &Array2<f32>| -> f64 {
        let (y, _) = l.forward(p, x.clone());
        y.iter().zip(c.iter()).map(|(&a, &b)| f64::from(a * b)).sum()
    };
    let mut g = vec![0.0; off];
    let dx = l.backward(&p, x.view(), c.view(), &mut g, true).unwrap();
    let h = 1e-2;
    for i in 0..off {
        let o = p[i];
        p[i] = o + h;
        let lp = loss(&p, &x);
        p[i] = o - h;
        let lm = loss(&p, &x);
        p[i] = o;
        let fd = (lp - lm) / (2.0 * f64::from(h));
        assert!((fd - f64::from(g[i])).abs() < 1e-3, "w {i}");
    }
    for r in 0..4 {
        for k in 0..3 {
            let mut xp = x.clone();
            xp[[r, k]] += h;
            let mut xm = x.clone();
            xm[[r, k]] -= h;
            let fd = (loss(&p, &xp) - loss(&p, &xm)) / (2.0 * f64::from(h));
            assert!((fd - f64::from(dx[[r, k]])).abs() < 1e-3, "x ({r},{k})");
        }
    }
}

#[test]
fn one_hot_gather_equals_the_dense_product() {
    let mut off = 0;
    let e = Embedding::alloc(&mut off, 5, 3);
    let p: Vec<f32> = (0..off).map(|i| i as f32 * 0.1).collect();
    let idx = [4usize, 0, 2];
    let mut y = Array2::zeros((3, 3));
    e.forward_add(&p, &idx, &mut y);
    let table = ArrayView2::from_shape((5, 3), &p[..15]).unwrap();
    let onehot = Array2::from_shape_fn((3, 5), |(r, c)| if idx[r] == c { 1.0 } else { 0.0 });
    assert_eq!(y, onehot.dot(&table));
}

#[test]
fn soft_update_moves_target_by_tau() {
    let mut rng = rng_from_seed(2);
    let spec = NetSpec {
        input: InputSpec::Dense(2),
        msg_in: 0,
        hidden: vec![3],
        out: 1,
        dueling: 0,
        model: NetModel::Dial,
    };
    let online = Net::new(spec.clone(), &mut rng).unwrap();
    let mut target = Net::new(spec, &mut rng).unwrap();
    let before = target.params.clone();
    target.soft_update_from(&online, 0.25);
    for ((t, b), o) in target.params.iter().zip(&before).zip(&online.params) {
        assert!((t - (0.25 * o + 0.75 * b)).abs() < 1e-6);
    }
}

#[test]
fn clipping_bounds_the_norm_and_optimizers_descend() {
    let mut g = vec![3.0, 4.0];
    let n = clip_grad_norm(&mut g, 1.0);
    assert!((n - 5.0).abs() < 1e-6);
    assert!((g[0] - 0.6).abs() < 1e-6 && (g[1] - 0.8).abs() < 1e-6);
    // Minimise (p - 3)^2 with each optimizer: both must get close to 3.
    for kind in [OptimizerKind::Adam, OptimizerKind::Rmsprop] {
        let mut p = vec![0.0f32];
        let mut opt = Optimizer::new(kind, 0.05, 1);
        for _ in 0..2000 {
            let g = vec![2.0 * (p[0] - 3.0)];
            opt.step(&mut p, &g);
        }
        assert!((p[0] - 3.0).abs() < 0.1, "{kind:?}: {}", p[0]);
    }
}

/// SGD's momentum follows PyTorch's two lines (buf <- mu buf + g, theta -=
/// lr buf) step by step, and still descends.
#[test]
fn sgd_momentum_accumulates_as_pytorch_does() {
    let params = OptimizerParams {
        momentum: 0.9,
        ..OptimizerParams::default()
    };
    let mut opt = Optimizer::with_params(OptimizerKind::Sgd, 0.1, 1, params);
    let mut p = vec![0.0f32];
    opt.step(&mut p, &[1.0]);
    assert!((p[0] + 0.1).abs() < 1e-7, "{}", p[0]);
    opt.step(&mut p, &[2.0]);
    // buf = 0.9 x 1 + 2 = 2.9: p = -0.1 - 0.29.
    assert!((p[0] + 0.39).abs() < 1e-6, "{}", p[0]);
    let mut opt = Optimizer::with_params(OptimizerKind::Sgd, 0.01, 1, params);
    let mut p = vec![0.0f32];
    for _ in 0..2000 {
        let g = vec![2.0 * (p[0] - 3.0)];
        opt.step(&mut p, &g);
    }
    assert!((p[0] - 3.0).abs() < 1e-3, "{}", p[0]);
}

/// Adam's first step is lr g / (|g| + eps) (both moments bias-corrected):
/// about lr for a gradient far above eps whatever its size, about lr g / eps
/// for one far below it. The second is what `--adam-eps` changes.
#[test]
fn adam_epsilon_scales_the_step_of_a_vanishing_gradient() {
    let lr = 1e-3f32;
    for (eps, g, want) in [
        (1e-8f32, 1e-6f32, lr * 1e-6 / (1e-6 + 1e-8)),
        (1e-8, 1e-2, lr * 1e-2 / (1e-2 + 1e-8)),
        (1e-4, 1e-6, lr * 1e-6 / (1e-6 + 1e-4)),
        (1e-4, 1e-2, lr * 1e-2 / (1e-2 + 1e-4)),
    ] {
        let params = OptimizerParams {
            adam_eps: eps,
            ..OptimizerParams::default()
        };
        let mut opt = Optimizer::with_params(OptimizerKind::Adam, lr, 1, params);
        let mut p = vec![0.0f32];
        opt.step(&mut p, &[g]);
        let step = -p[0];
        assert!(
            (step - want).abs() <= 1e-3 * want,
            "eps {eps}, g {g}: step {step}, want {want}"
        );
    }
    // The default is the one `Optimizer::new` builds, bit for bit.
    let (mut a, mut b) = (vec![0.5f32, -0.25], vec![0.5f32, -0.25]);
    let mut x = Optimizer::new(OptimizerKind::Adam, lr, 2);
    let mut y = Optimizer::with_params(OptimizerKind::Adam, lr, 2, OptimizerParams::default());
    for k in 0..10 {
        let g = [0.1 * k as f32, -1e-7];
        x.step(&mut a, &g);
        y.step(&mut b, &g);
    }
    assert_eq!(a, b);
}

#[test]
fn saved_networks_round_trip_to_the_same_outputs() {
    let mut rng = rng_from_seed(8);
    let spec = NetSpec {
        input: InputSpec::OneHot(5),
        msg_in: 3,
        hidden: vec![4, 4],
        out: 2,
        dueling: 0,
        model: NetModel::Dial,
    };
    let net = Net::new(spec, &mut rng).unwrap();
    let json = serde_json::to_string(&net.to_saved()).unwrap();
    let back = Net::from_saved(serde_json::from_str(&json).unwrap()).unwrap();
    let obs = Obs::Index(vec![0, 4, 2]);
    let msg = Array2::from_shape_fn((3, 3), |(i, j)| ((i + j) % 2) as f32);
    assert_eq!(
        net.predict(obs.clone(), Some(msg.clone())),
        back.predict(obs, Some(msg))
    );
    let mut bad = net.to_saved();
    bad.params.pop();
    assert!(Net::from_saved(bad).unwrap_err().to_string().contains("parameters"));
}

#[test]
fn bad_shapes_are_errors() {
    let mut rng = rng_from_seed(0);
    let spec = NetSpec {
        input: InputSpec::OneHot(4),
        msg_in: 0,
        hidden: vec![],
        out: 2,
        dueling: 0,
        model: NetModel::Dial,
    };
    assert!(Net::new(spec, &mut rng).is_err());
}
