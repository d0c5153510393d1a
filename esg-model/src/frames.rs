//! Frames in the types: a vector knows its frame and a direction-cosine matrix knows which two
//! frames it maps between, so `C^a_b · C^b_c` compiles and `C^a_b · C^c_d` does not.
//!
//! ```
//! use esg_model::frames::{Body, Dcm, Geographic, Inertial, Vec3};
//! let c_i_h: Dcm<Inertial, Geographic> = Dcm::identity();
//! let c_h_c: Dcm<Geographic, Body> = Dcm::identity();
//! let up_body: Vec3<Body> = Vec3::new(0.0, 0.0, 1.0);
//! let up_inertial: Vec3<Inertial> = c_i_h * c_h_c * up_body;
//! assert_eq!(up_inertial.z(), 1.0);
//! ```

use core::fmt;
use core::marker::PhantomData;
use core::ops::{Add, Mul, Neg, Sub};
use nalgebra::{Matrix3, Vector3};

/// A coordinate frame of ALGORITHMS.md §1 (a zero-sized marker).
pub trait Frame: Copy + Default + fmt::Debug + PartialEq + 'static {
    /// Short name used in debug output.
    const NAME: &'static str;
}

macro_rules! frames {
    ($($(#[$doc:meta])* $name:ident = $s:literal;)*) => {$(
        $(#[$doc])*
        #[derive(Clone, Copy, Default, Debug, PartialEq, Eq)]
        pub struct $name;
        impl Frame for $name { const NAME: &'static str = $s; }
    )*};
}

frames! {
    /// `i`: in3 along the Earth's spin axis, in1 to the vernal equinox.
    Inertial = "i";
    /// `h`: East, North, Up (ellipsoid normal).
    Geographic = "h";
    /// `c`: starboard, bow, mast.
    Body = "c";
    /// `b`: instrument mount, yb toward the celestial north pole at installation.
    Mount = "b";
    /// `kp`: ESG case, zkp toward the south celestial pole; turns about zkp by ψ.
    Case = "kp";
    /// `kn`: pickoff (measurement) axes, the case axes turned by the misalignment δ.
    Pickoff = "kn";
    /// `q`: gyroscopic triad (6), q2 = h1.
    Triad = "q";
    /// `int`: the triad frozen at the last correction instant.
    QuasiInertial = "int";
}

/// A 3-vector resolved in frame `F`.
#[derive(Clone, Copy, PartialEq)]
pub struct Vec3<F: Frame> {
    /// The coordinates.
    pub v: Vector3<f64>,
    _frame: PhantomData<F>,
}

impl<F: Frame> fmt::Debug for Vec3<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "Vec3<{}>({}, {}, {})",
            F::NAME,
            self.v.x,
            self.v.y,
            self.v.z
        )
    }
}

impl<F: Frame> Vec3<F> {
    /// From coordinates.
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Self::from_vector(Vector3::new(x, y, z))
    }
    /// Tags a nalgebra vector with the frame.
    pub const fn from_vector(v: Vector3<f64>) -> Self {
        Self {
            v,
            _frame: PhantomData,
        }
    }
    /// From an array.
    pub fn from_array(a: [f64; 3]) -> Self {
        Self::new(a[0], a[1], a[2])
    }
    /// The zero vector.
    pub fn zeros() -> Self {
        Self::from_vector(Vector3::zeros())
    }
    /// Coordinates as an array.
    pub fn to_array(&self) -> [f64; 3] {
        [self.v.x, self.v.y, self.v.z]
    }
    /// First coordinate.
    pub fn x(&self) -> f64 {
        self.v.x
    }
    /// Second coordinate.
    pub fn y(&self) -> f64 {
        self.v.y
    }
    /// Third coordinate.
    pub fn z(&self) -> f64 {
        self.v.z
    }
    /// Scalar product (same frame only).
    pub fn dot(&self, o: &Self) -> f64 {
        self.v.dot(&o.v)
    }
    /// Vector product (same frame only).
    pub fn cross(&self, o: &Self) -> Self {
        Self::from_vector(self.v.cross(&o.v))
    }
    /// Euclidean norm.
    pub fn norm(&self) -> f64 {
        self.v.norm()
    }
    /// Unit vector along `self`.
    pub fn normalize(&self) -> Self {
        Self::from_vector(self.v.normalize())
    }
    /// `self · s`.
    pub fn scale(&self, s: f64) -> Self {
        Self::from_vector(self.v * s)
    }
}

impl<F: Frame> Add for Vec3<F> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::from_vector(self.v + o.v)
    }
}
impl<F: Frame> Sub for Vec3<F> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::from_vector(self.v - o.v)
    }
}
impl<F: Frame> Neg for Vec3<F> {
    type Output = Self;
    fn neg(self) -> Self {
        Self::from_vector(-self.v)
    }
}

/// The direction-cosine matrix `C^To_From`: `x^To = C^To_From x^From`.
#[derive(Clone, Copy, PartialEq)]
pub struct Dcm<To: Frame, From: Frame> {
    /// The matrix.
    pub m: Matrix3<f64>,
    _frames: PhantomData<(To, From)>,
}

impl<To: Frame, From: Frame> fmt::Debug for Dcm<To, From> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "C^{}_{}{:?}", To::NAME, From::NAME, self.m)
    }
}

impl<To: Frame, From: Frame> Dcm<To, From> {
    /// Tags a matrix with the frames it maps between.
    pub const fn from_matrix(m: Matrix3<f64>) -> Self {
        Self {
            m,
            _frames: PhantomData,
        }
    }
    /// The identity (frames that coincide).
    pub fn identity() -> Self {
        Self::from_matrix(Matrix3::identity())
    }
    /// `C^From_To = (C^To_From)^T`.
    pub fn transpose(&self) -> Dcm<From, To> {
        Dcm::from_matrix(self.m.transpose())
    }
    /// Row-major element access.
    pub fn at(&self, row: usize, col: usize) -> f64 {
        self.m[(row, col)]
    }
    /// Row-major copy, as in the golden vectors.
    pub fn to_rows(&self) -> [[f64; 3]; 3] {
        let m = &self.m;
        [
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ]
    }
}

impl<A: Frame, B: Frame, C: Frame> Mul<Dcm<B, C>> for Dcm<A, B> {
    type Output = Dcm<A, C>;
    fn mul(self, o: Dcm<B, C>) -> Dcm<A, C> {
        Dcm::from_matrix(self.m * o.m)
    }
}

impl<A: Frame, B: Frame> Mul<Vec3<B>> for Dcm<A, B> {
    type Output = Vec3<A>;
    fn mul(self, v: Vec3<B>) -> Vec3<A> {
        Vec3::from_vector(self.m * v.v)
    }
}

/// Active right-handed rotation about x (ALGORITHMS.md §0).
pub fn rx(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Active right-handed rotation about y.
pub fn ry(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Active right-handed rotation about z.
pub fn rz(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// `[v×]`, with `[v×] w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation by the rotation vector `phi` (Rodrigues, the exponential map of SO(3)).
pub fn rotation_from_vector(phi: &Vector3<f64>) -> Matrix3<f64> {
    let a = phi.norm();
    let k = skew(phi);
    if a < 1e-8 {
        // Series to second order: exact to 1e-24 at this size.
        return Matrix3::identity() + k + k * k * 0.5;
    }
    Matrix3::identity() + k * (a.sin() / a) + k * k * ((1.0 - a.cos()) / (a * a))
}

/// `R(phi) v` (Rodrigues on the vector, no matrix): `v + s φ × v + c φ × (φ × v)` with
/// s = sin a / a and c = (1 − cos a)/a², by their series below a = 1e-3 (exact in f64 there).
pub fn rotate_by_vector(phi: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    let a2 = phi.norm_squared();
    if a2 == 0.0 {
        return *v;
    }
    let (s, c) = if a2 < 1e-6 {
        (
            1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0)),
            0.5 * (1.0 - a2 / 12.0 * (1.0 - a2 / 30.0 * (1.0 - a2 / 56.0))),
        )
    } else {
        let a = a2.sqrt();
        let (s, c) = a.sin_cos();
        (s / a, (1.0 - c) / a2)
    };
    let cross = phi.cross(v);
    v + cross * s + phi.cross(&cross) * c
}

/// [`rotation_from_vector`] and [`left_jacobian`] of the same `phi`, with one sincos.
pub fn rotation_and_left_jacobian(phi: &Vector3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let a = phi.norm();
    if a < 1e-6 {
        return (rotation_from_vector(phi), left_jacobian(phi));
    }
    let k = skew(phi);
    let kk = k * k;
    let (s, c) = a.sin_cos();
    let a2 = a * a;
    (
        Matrix3::identity() + k * (s / a) + kk * ((1.0 - c) / a2),
        Matrix3::identity() + k * ((1.0 - c) / a2) + kk * ((a - s) / (a2 * a)),
    )
}

/// Left Jacobian of SO(3) at `phi`: `R(phi + dphi) ≈ R(J_l dphi) R(phi)`.
pub fn left_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let a = phi.norm();
    let k = skew(phi);
    if a < 1e-6 {
        return Matrix3::identity() + k * 0.5 + k * k * (1.0 / 6.0);
    }
    let a2 = a * a;
    Matrix3::identity() + k * ((1.0 - a.cos()) / a2) + k * k * ((a - a.sin()) / (a2 * a))
}
