//! burn-flex's matrix product against an f64 reference on the shapes training multiplies:
//! the networks' layers forward (`x·W`) and the two products of their backward pass (`g·Wᵀ`
//! and `xᵀ·g`, through transposed views), at the rollout's, the minibatches' and odd row
//! counts (kernel tails). It checks whichever kernels this build dispatches to (gemm's AVX2
//! and FMA ones, or its AVX-512 ones with burn's `x86-v4` feature on a CPU that has them).
//! The rollout's inference on padded weight rows is checked against the plain network.

use amp::nets::{InferenceMlp, Mlp};
use amp::rng::seeded;
use burn::tensor::{Device, Tensor, TensorData};

/// `len` numbers in [−1, 1) from a fixed linear congruential sequence.
fn values(len: usize, seed: u64) -> Vec<f32> {
    let mut state = seed.wrapping_mul(6_364_136_223_846_793_005) ^ 0x9e37_79b9_7f4a_7c15;
    (0..len)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 40) as f32 / (1u64 << 23) as f32 - 1.0
        })
        .collect()
}

fn tensor(data: &[f32], rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data.to_vec(), [rows, cols]), device)
}

fn host(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().expect("f32 data")
}

/// `a·b` for row-major `a` `[m, k]` and `b` `[k, n]`, in f64, with `Σ|a·b|` per entry (the
/// scale rounding errors grow with).
fn reference(a: &[f32], b: &[f32], m: usize, k: usize, n: usize) -> (Vec<f64>, Vec<f64>) {
    let (mut out, mut scale) = (vec![0.0; m * n], vec![0.0; m * n]);
    for i in 0..m {
        for p in 0..k {
            let x = f64::from(a[i * k + p]);
            for j in 0..n {
                let term = x * f64::from(b[p * n + j]);
                out[i * n + j] += term;
                scale[i * n + j] += term.abs();
            }
        }
    }
    (out, scale)
}

fn transposed(data: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut out = vec![0.0; data.len()];
    for r in 0..rows {
        for c in 0..cols {
            out[c * rows + r] = data[r * cols + c];
        }
    }
    out
}

/// The worst error of `product` against the reference, relative to `Σ|a·b|`.
fn worst_error(product: &[f32], (exact, scale): &(Vec<f64>, Vec<f64>)) -> f64 {
    product
        .iter()
        .zip(exact.iter().zip(scale))
        .map(|(&p, (&e, &s))| (f64::from(p) - e).abs() / s.max(f64::MIN_POSITIVE))
        .fold(0.0, |worst, err| {
            if err.is_nan() {
                f64::INFINITY
            } else {
                worst.max(err)
            }
        })
}

#[test]
fn matrix_products_match_an_f64_reference_on_the_training_shapes() {
    let device = Device::flex();
    // (inputs, outputs) of the layers: observation 229 and AMP 210 in, hidden 256 or 1024,
    // actions 28 and a value or logit 1 out.
    let layers = [
        (229, 256),
        (256, 256),
        (256, 28),
        (256, 1),
        (210, 256),
        (229, 1024),
        (1024, 1024),
        (1024, 28),
    ];
    // One row, kernel tails, the rollout's 32 environments, 33, and minibatch sizes.
    let row_counts = [1, 7, 16, 32, 33, 255, 256, 1024];
    // f32 sums of k terms: the worst case grows like k·ε; these shapes sum at most 1024.
    const TOLERANCE: f64 = 1e-5;
    // The largest product checked, in multiply-adds. CI also runs this test under an emulated
    // CPU without AVX-512, where a smaller limit keeps it to a minute.
    let max_work: usize = std::env::var("STRIDE_MATMUL_MAX_WORK")
        .ok()
        .map(|v| {
            v.parse()
                .expect("STRIDE_MATMUL_MAX_WORK: a number of multiply-adds")
        })
        .unwrap_or(64 << 20);
    for &(k, n) in &layers {
        for &m in &row_counts {
            if m * k * n > max_work {
                continue;
            }
            let x = values(m * k, (m * 7 + k) as u64);
            let w = values(k * n, (k * 13 + n) as u64);
            let g = values(m * n, (m * 17 + n) as u64);

            // Forward: x·W.
            let forward = host(tensor(&x, m, k, &device).matmul(tensor(&w, k, n, &device)));
            let err = worst_error(&forward, &reference(&x, &w, m, k, n));
            assert!(err <= TOLERANCE, "x·W, [{m}, {k}]×[{k}, {n}]: {err:e}");

            // Backward to the input: g·Wᵀ, Wᵀ a transposed view of the stored [k, n].
            let w_t = tensor(&w, k, n, &device).transpose();
            let to_input = host(tensor(&g, m, n, &device).matmul(w_t));
            let err = worst_error(&to_input, &reference(&g, &transposed(&w, k, n), m, n, k));
            assert!(err <= TOLERANCE, "g·Wᵀ, [{m}, {n}]×[{n}, {k}]: {err:e}");

            // Backward to the weights: xᵀ·g, xᵀ a transposed view of the stored [m, k].
            let x_t = tensor(&x, m, k, &device).transpose();
            let to_weights = host(x_t.matmul(tensor(&g, m, n, &device)));
            let err = worst_error(&to_weights, &reference(&transposed(&x, m, k), &g, k, m, n));
            assert!(err <= TOLERANCE, "xᵀ·g, [{k}, {m}]×[{m}, {n}]: {err:e}");
        }
    }
}

#[test]
fn the_reference_catches_a_wrong_product() {
    // The check itself: one entry off by a part in 10^4 is far outside the tolerance.
    let (m, k, n) = (3, 229, 28);
    let x = values(m * k, 1);
    let w = values(k * n, 2);
    let exact = reference(&x, &w, m, k, n);
    let mut product: Vec<f32> = exact.0.iter().map(|&v| v as f32).collect();
    assert!(worst_error(&product, &exact) < 1e-7);
    product[40] += 1e-4 * exact.1[40] as f32;
    assert!(worst_error(&product, &exact) > 5e-5);
    product[40] = f32::NAN;
    assert!(worst_error(&product, &exact).is_infinite());
}

/// How many of two equally long outputs differ in any bit.
fn differing_bits(a: &[f32], b: &[f32]) -> usize {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .filter(|(x, y)| x.to_bits() != y.to_bits())
        .count()
}

#[test]
fn inference_on_padded_weight_rows_repeats_the_network_bit_for_bit() {
    // The rollout runs its networks through `InferenceMlp`, whose weights are strided views
    // with padded rows. Its outputs must be exactly `Mlp::forward`'s, or a seeded run would
    // change with it: the rollout's batch, the bootstrap's odd row counts, and more rows than
    // one of its chunks.
    let device = Device::flex();
    for (hidden, output) in [
        (vec![256, 256], 28),
        (vec![1024, 1024], 28),
        (vec![1024, 512], 1),
    ] {
        let net = Mlp::new(229, &hidden, output, 0.5, &mut seeded(3), &device);
        let padded = InferenceMlp::new(&net);
        assert_eq!((padded.input_dim(), padded.output_dim()), (229, output));
        let rows_to_check: &[usize] = if hidden[0] == 1024 {
            &[1, 32, 33]
        } else {
            &[1, 7, 32, 4100]
        };
        for &rows in rows_to_check {
            let x = values(rows * 229, rows as u64);
            let plain = host(net.forward(tensor(&x, rows, 229, &device)));
            let fast = padded.forward_host(&x, rows);
            assert_eq!(fast.len(), rows * output);
            let differing = differing_bits(&plain, &fast);
            assert_eq!(
                differing, 0,
                "{hidden:?}, {rows} rows: {differing} outputs differ"
            );
        }
    }
}

#[test]
fn inference_on_halves_of_a_batch_repeats_the_whole_batch_bit_for_bit() {
    // The rollout's two workers each run the networks on their half of the environments; the
    // rows must come out as they do from one pass over the whole batch, or a run would depend
    // on the number of threads.
    let device = Device::flex();
    for (hidden, output) in [
        (vec![256, 256], 28),
        (vec![256, 256], 1),
        (vec![1024, 1024], 28),
        (vec![1024, 1024], 1),
    ] {
        let net = Mlp::new(197, &hidden, output, 0.5, &mut seeded(5), &device);
        let net = InferenceMlp::new(&net);
        for rows in [32, 33, 64, 16, 8, 4] {
            let x = values(rows * 197, 7 + rows as u64);
            let whole = net.forward_host(&x, rows);
            let mid = rows / 2;
            let mut halves = net.forward_host(&x[..mid * 197], mid);
            halves.extend(net.forward_host(&x[mid * 197..], rows - mid));
            let differing = differing_bits(&whole, &halves);
            assert_eq!(
                differing, 0,
                "{hidden:?} → {output}, {rows} rows: {differing} differ"
            );
            // A worker runs its products on its own thread; burn-flex splits the large ones
            // over the pool. Either way, the same bits.
            let here = net.forward_host_here(&x, rows);
            let differing = differing_bits(&whole, &here);
            assert_eq!(
                differing, 0,
                "{hidden:?} → {output}, {rows} rows on one thread: {differing} differ"
            );
        }
    }
}
