//! Small linear-algebra vocabulary shared by the engine (nalgebra types).

/// A 3-vector in metres, m/s or newtons (SI).
pub type Vec3 = nalgebra::Vector3<f64>;
/// A 3×3 tensor (stresses in Pa).
pub type Mat3 = nalgebra::Matrix3<f64>;

/// Eigenvalues of the symmetric part of `m`, ascending (principal stresses).
pub fn principal_values(m: &Mat3) -> [f64; 3] {
    let sym = (m + m.transpose()) * 0.5;
    let eig = nalgebra::SymmetricEigen::new(sym);
    let mut v = [eig.eigenvalues[0], eig.eigenvalues[1], eig.eigenvalues[2]];
    v.sort_by(|a, b| a.total_cmp(b));
    v
}

/// Row-major copy of a 3×3 matrix.
pub fn row_major(m: &Mat3) -> [f64; 9] {
    let mut out = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            out[3 * r + c] = m[(r, c)];
        }
    }
    out
}
