//! Proves the libtorch set-up: tch links, and the test binary finds libtorch at run time by itself (rpath).

#[test]
fn tch_computes_on_cpu() {
    let t = tch::Tensor::from_slice(&[1.5f32, 2.0, -0.5]);
    let sum = t.sum(tch::Kind::Float).double_value(&[]);
    assert_eq!(sum, 3.0);
}
