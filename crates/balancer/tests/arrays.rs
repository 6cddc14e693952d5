//! The ndarray front end: the same numbers as the slice functions, on contiguous and strided
//! views of any shape.

use balancer::{IterationRewards, mix, mix_arrays};
use ndarray::{Array, Array2, Array3, ShapeBuilder, s};

/// A deterministic `[rows, cols]` block of distinct rewards.
fn block(rows: usize, cols: usize, scale: f32) -> Array2<f32> {
    Array2::from_shape_fn((rows, cols), |(i, j)| {
        scale * (((i * 31 + j * 17) % 23) as f32 - 11.0) / 7.0
    })
}

#[test]
fn contiguous_arrays_mix_as_the_slice_function_does() {
    let (task, style) = (block(32, 16, 1.0), block(16, 32, 0.5).reversed_axes());
    let style = style.as_standard_layout().into_owned();
    let mut out = Array2::zeros((32, 16));
    mix_arrays(0.3, task.view(), style.view(), out.view_mut());
    let mut expected = vec![0.0; 32 * 16];
    mix(
        0.3,
        task.as_slice().unwrap(),
        style.as_slice().unwrap(),
        &mut expected,
    );
    assert_eq!(out.as_slice().unwrap(), &expected[..]);
}

#[test]
fn strided_and_mixed_layout_views_mix_element_by_element() {
    let task = block(40, 30, 1.0);
    let style = block(40, 30, -0.7);
    // Every other row of the task, every third column of the style's transpose (same shape),
    // written into a column-major output.
    let t = task.slice(s![..;2, ..10]);
    let st = style.t();
    let s = st.slice(s![..;3, ..20;1]).reversed_axes();
    let s = s.slice(s![..20, ..]);
    assert_eq!(t.shape(), s.shape());
    let mut out = Array::zeros((20, 10).f());
    mix_arrays(0.8, t, s, out.view_mut());
    for ((i, j), &o) in out.indexed_iter() {
        let expected = s[[i, j]] + 0.8 * (t[[i, j]] - s[[i, j]]);
        assert_eq!(o, expected, "element ({i}, {j})");
    }
}

#[test]
fn any_number_of_axes_mixes() {
    let task = Array3::from_shape_fn((4, 5, 6), |(a, b, c)| (a * 30 + b * 6 + c) as f32);
    let style = Array3::from_shape_fn((4, 5, 6), |(a, b, c)| -((a + b + c) as f32));
    let mut out = Array3::zeros((4, 5, 6));
    mix_arrays(0.5, task.view(), style.view(), out.view_mut());
    assert_eq!(out[[3, 4, 5]], 0.5 * (119.0 - 12.0));
    assert_eq!(out[[0, 0, 0]], 0.0);
    let zero_weight = {
        let mut o = Array3::zeros((4, 5, 6));
        mix_arrays(0.0, task.view(), style.view(), o.view_mut());
        o
    };
    assert_eq!(zero_weight, style);
}

#[test]
#[should_panic(expected = "must have one shape")]
fn arrays_of_different_shapes_are_refused() {
    let (task, style) = (block(4, 4, 1.0), block(4, 5, 1.0));
    let mut out = Array2::zeros((4, 4));
    mix_arrays(
        0.5,
        task.view(),
        style.slice(s![.., ..4]).t(),
        out.view_mut(),
    );
    // Same shape after slicing: the next call has a real mismatch.
    mix_arrays(0.5, task.view(), style.view(), out.view_mut());
}

#[test]
fn batch_means_from_arrays_equal_those_from_slices() {
    let task = block(32, 32, 1.0);
    let style = block(32, 32, -0.4);
    let from_slices =
        IterationRewards::from_batch(task.as_slice().unwrap(), style.as_slice().unwrap(), 0.25);
    assert_eq!(
        IterationRewards::from_arrays(task.view(), style.view(), 0.25),
        from_slices
    );
    // A strided view is read in place: its means are those of the copied elements.
    let (t, s) = (task.slice(s![.., ..;4]), style.t());
    let copied_t: Vec<f32> = t.iter().copied().collect();
    let copied_s: Vec<f32> = s.iter().copied().collect();
    let strided = IterationRewards::from_arrays(t, s, 0.75);
    let expected = IterationRewards::from_batch(&copied_t, &copied_s, 0.75);
    assert!((strided.task_abs - expected.task_abs).abs() < 1e-6);
    assert!((strided.style_abs - expected.style_abs).abs() < 1e-6);
    assert!((strided.style_mean - expected.style_mean).abs() < 1e-6);
    assert!(strided.task_abs > 0.0 && strided.style_mean != 0.0);
    // Empty arrays give zeros, as empty slices do.
    let empty = Array2::<f32>::zeros((0, 8));
    let none = IterationRewards::from_arrays(empty.view(), empty.view(), 0.0);
    assert_eq!(
        (none.task_abs, none.style_abs, none.style_mean),
        (0.0, 0.0, 0.0)
    );
}

/// The ndarray front end's signatures (see `public_api.rs`).
#[test]
fn the_array_functions_keep_their_signatures() {
    use ndarray::{ArrayView2, ArrayViewMut2, Ix2};
    let _: fn(f32, ArrayView2<f32>, ArrayView2<f32>, ArrayViewMut2<f32>) = mix_arrays::<Ix2>;
    let _: fn(ArrayView2<f32>, ArrayView2<f32>, f32) -> IterationRewards =
        IterationRewards::from_arrays::<Ix2, Ix2>;
}
