//! NumPy arrays in and out: checked reads of the caller's arrays (shape, dtype) into Rust
//! buffers, and the file layouts of docs/conventions.md §6 written into NumPy arrays.

use fastrod_core::{Mat3, Posture, Strain, Vec3};
use numpy::{
    PyArray, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyString;

use crate::errors::invalid;

/// Two arrays, e.g. `(position, director)` or `(kappa, nu)`.
pub type ArrayPair<'py> = (Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>);

/// `(a, b, c)` as Python prints a shape.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [a] => format!("({a},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The expected shape, `None` for a free axis (printed `T`).
fn expected_text(shape: &[Option<usize>]) -> String {
    let parts: Vec<String> = shape
        .iter()
        .map(|d| d.map_or_else(|| "T".to_string(), |d| d.to_string()))
        .collect();
    if parts.len() == 1 {
        format!("({},)", parts[0])
    } else {
        format!("({})", parts.join(", "))
    }
}

fn check_shape(name: &str, got: &[usize], want: &[Option<usize>], hint: &str) -> PyResult<()> {
    let fits =
        got.len() == want.len() && got.iter().zip(want).all(|(g, w)| w.is_none_or(|w| *g == w));
    if fits {
        Ok(())
    } else {
        Err(invalid(format!(
            "`{name}` has shape {} but must be {}: {hint}",
            shape_text(got),
            expected_text(want)
        )))
    }
}

/// `numpy.asarray(obj)`, with the caller's error as a [`FastrodError`](crate::errors::FastrodError).
fn as_ndarray<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyUntypedArray>> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let a = np
        .call_method1("asarray", (obj,))
        .map_err(|e| invalid(format!("`{name}` is not an array of numbers: {e}")))?;
    Ok(a.cast_into::<PyUntypedArray>()?)
}

/// `obj` as a float64 array: float64 arrays as they are; other real dtypes (float32,
/// integers) widened; lists and tuples converted; anything else (complex, bool, strings,
/// objects) refused.
fn float64_array<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        return Ok(a.clone());
    }
    let a = as_ndarray(obj, name)?;
    let dtype = a.dtype();
    let kind = dtype.kind();
    if !matches!(kind, b'f' | b'i' | b'u') {
        return Err(invalid(format!(
            "`{name}` must hold real numbers (dtype float64); got dtype {}",
            dtype.str()?
        )));
    }
    let wide = a.call_method1("astype", ("float64",))?;
    Ok(wide.cast_into::<PyArrayDyn<f64>>()?)
}

/// Reads `obj` into `out` (C order) after checking its shape against `want` (`None`: any
/// length); returns the shape. `hint` says what the array holds.
pub fn read_f64(
    obj: &Bound<'_, PyAny>,
    name: &str,
    want: &[Option<usize>],
    hint: &str,
    out: &mut Vec<f64>,
) -> PyResult<Vec<usize>> {
    // the fast path of every per-frame call: a C-contiguous float64 array
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>()
        && a.is_c_contiguous()
    {
        let shape = a.shape();
        check_shape(name, shape, want, hint)?;
        out.clear();
        // SAFETY: the GIL is held for the whole copy and no Python code runs during it;
        // the bindings never hold a mutable borrow of a caller's array. (This skips
        // rust-numpy's dynamic borrow tracking, which costs more than the copy of a frame;
        // an array written concurrently by native code that released the GIL would be
        // read torn, as by any C extension.)
        out.extend_from_slice(unsafe { a.as_slice() }.map_err(|e| invalid(e.to_string()))?);
        return Ok(shape.to_vec());
    }
    let a = float64_array(obj, name)?;
    let shape = a.shape().to_vec();
    check_shape(name, &shape, want, hint)?;
    let ro = a
        .try_readonly()
        .map_err(|e| invalid(format!("`{name}` cannot be read: {e}")))?;
    out.clear();
    // in logical (C) order whatever the memory layout (`as_slice` would give a
    // Fortran-ordered array's memory order)
    out.extend(ro.as_array().iter().copied());
    Ok(shape)
}

/// Reads a boolean array (`valid` flags) into `out` after checking its shape; returns the
/// shape.
pub fn read_bool(
    obj: &Bound<'_, PyAny>,
    name: &str,
    want: &[Option<usize>],
    hint: &str,
    out: &mut Vec<bool>,
) -> PyResult<Vec<usize>> {
    if let Ok(a) = obj.cast::<PyArrayDyn<bool>>()
        && a.is_c_contiguous()
    {
        let shape = a.shape();
        check_shape(name, shape, want, hint)?;
        out.clear();
        // SAFETY: as in `read_f64`.
        out.extend_from_slice(unsafe { a.as_slice() }.map_err(|e| invalid(e.to_string()))?);
        return Ok(shape.to_vec());
    }
    let a = match obj.cast::<PyArrayDyn<bool>>() {
        Ok(a) => a.clone(),
        Err(_) => {
            let a = as_ndarray(obj, name)?;
            let dtype = a.dtype();
            if dtype.kind() != b'b' {
                return Err(invalid(format!(
                    "`{name}` must be booleans (dtype bool); got dtype {} (use `{name}.astype(bool)`)",
                    dtype.str()?
                )));
            }
            a.cast_into::<PyArrayDyn<bool>>()?
        }
    };
    let shape = a.shape().to_vec();
    check_shape(name, &shape, want, hint)?;
    let ro = a
        .try_readonly()
        .map_err(|e| invalid(format!("`{name}` cannot be read: {e}")))?;
    out.clear();
    // in logical (C) order whatever the memory layout (`as_slice` would give a
    // Fortran-ordered array's memory order)
    out.extend(ro.as_array().iter().copied());
    Ok(shape)
}

/// A path argument (`str` or `os.PathLike`) as a Rust path.
pub fn path_of(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<std::path::PathBuf> {
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(s.to_str()?.into());
    }
    let os = obj.py().import("os")?;
    let fs = os
        .call_method1("fspath", (obj,))
        .map_err(|_| invalid(format!("`{name}` must be a path (str or os.PathLike)")))?;
    let s = fs
        .cast::<PyString>()
        .map_err(|_| invalid(format!("`{name}` must be a text path, not bytes")))?;
    Ok(s.to_str()?.into())
}

/// A new float64 array of `shape`, filled by `fill` (C order).
pub fn new_f64<'py>(
    py: Python<'py>,
    shape: &[usize],
    fill: impl FnOnce(&mut [f64]),
) -> Bound<'py, PyArrayDyn<f64>> {
    let a = PyArray::<f64, _>::zeros(py, shape, false);
    // SAFETY: the array was just created here and no other reference to it exists yet.
    let s = unsafe { a.as_slice_mut() }.expect("a new array is contiguous");
    fill(s);
    a
}

/// The buffer of a new float64 array, to be filled with the GIL released (see
/// [`new_f64_unfilled`]).
pub struct Unfilled {
    data: *mut f64,
    len: usize,
}

// SAFETY: the buffer belongs to an array made by `new_f64_unfilled` and not yet handed to
// Python: no other code reads or writes it until the fill is over, on whichever thread.
unsafe impl Send for Unfilled {}

impl Unfilled {
    /// The buffer, C order.
    pub fn slice(&mut self) -> &mut [f64] {
        // SAFETY: `data..data+len` is the array's buffer (see `new_f64_unfilled`), alive
        // as long as the array, which the caller holds while it fills.
        unsafe { std::slice::from_raw_parts_mut(self.data, self.len) }
    }
}

/// A new float64 array of `shape` (zeros) and its buffer, for filling with the GIL released
/// (`py.detach`) before the array is handed to Python: a large copy then does not hold up
/// the interpreter's other threads. The caller keeps the array alive and out of Python's
/// reach until the fill is done.
pub fn new_f64_unfilled<'py>(
    py: Python<'py>,
    shape: &[usize],
) -> (Bound<'py, PyArrayDyn<f64>>, Unfilled) {
    let a = PyArray::<f64, _>::zeros(py, shape, false);
    // SAFETY: the array was just created here and no other reference to it exists yet.
    let s = unsafe { a.as_slice_mut() }.expect("a new array is contiguous");
    let buffer = Unfilled {
        data: s.as_mut_ptr(),
        len: s.len(),
    };
    (a, buffer)
}

/// A new boolean array of `shape` from `values` (C order).
pub fn new_bool<'py>(
    py: Python<'py>,
    shape: &[usize],
    values: &[bool],
) -> Bound<'py, PyArrayDyn<bool>> {
    let a = PyArray::<bool, _>::zeros(py, shape, false);
    // SAFETY: as in `new_f64`.
    unsafe { a.as_slice_mut() }
        .expect("a new array is contiguous")
        .copy_from_slice(values);
    a
}

/// Writes node positions as `(3, n+1)`: `out[a, j]` = component `a` of `x_j`.
pub fn write_positions(out: &mut [f64], p: &Posture) {
    write_vectors(out, &p.position);
}

/// Writes element frames as `(3, 3, n)` in row form: `out[i, a, k]` = component `a` of
/// `d_(i+1)` of element `k` = `R_k[a][i]`.
pub fn write_directors(out: &mut [f64], p: &Posture) {
    let n = p.lab_from_material.len();
    for i in 0..3 {
        for a in 0..3 {
            let row = &mut out[(3 * i + a) * n..(3 * i + a + 1) * n];
            for (o, r) in row.iter_mut().zip(&p.lab_from_material) {
                *o = r.0[a][i];
            }
        }
    }
}

/// Writes a vector field as `(3, m)`: `out[a, i]` = component `a` of `v_i`.
pub fn write_vectors(out: &mut [f64], v: &[Vec3]) {
    let m = v.len();
    for a in 0..3 {
        for (o, x) in out[a * m..(a + 1) * m].iter_mut().zip(v) {
            *o = x[a];
        }
    }
}

/// Reads a vector field from `(3, m)` (the layout of [`write_vectors`]).
pub fn read_vectors(src: &[f64], v: &mut [Vec3]) {
    let m = v.len();
    for (i, x) in v.iter_mut().enumerate() {
        *x = Vec3::new(src[i], src[m + i], src[2 * m + i]);
    }
}

/// Writes rotations as `(M, 3, 3)` in row form: `out[m, i, a]` = component `a` of
/// `d_(i+1)` = `R_m[a][i]`.
pub fn write_row_forms(out: &mut [f64], r: &[Mat3]) {
    for (o, r) in out.chunks_exact_mut(9).zip(r) {
        for i in 0..3 {
            for a in 0..3 {
                o[3 * i + a] = r.0[a][i];
            }
        }
    }
}

/// Writes points as `(M, 3)`.
pub fn write_points(out: &mut [f64], x: &[Vec3]) {
    for (o, x) in out.chunks_exact_mut(3).zip(x) {
        o.copy_from_slice(&x.0);
    }
}

/// The strain field of `kappa (3, n−1)` and optional `nu (3, n)` (default: the rest `ν`),
/// checked against `n` elements.
pub fn read_strain(
    kappa: &Bound<'_, PyAny>,
    nu: Option<&Bound<'_, PyAny>>,
    rest: &Strain,
    arm_name: &str,
) -> PyResult<Strain> {
    let n = rest.nu.len();
    let mut buf = Vec::new();
    let mut strain = rest.clone();
    read_f64(
        kappa,
        "kappa",
        &[Some(3), Some(n - 1)],
        &format!(
            "curvature and twist per rest length on the n − 1 = {} Voronoi points of `{arm_name}` (docs/conventions.md §1)",
            n - 1
        ),
        &mut buf,
    )?;
    read_vectors(&buf, &mut strain.kappa);
    if let Some(nu) = nu {
        read_f64(
            nu,
            "nu",
            &[Some(3), Some(n)],
            &format!("shear and stretch on the n = {n} elements of `{arm_name}` (ν = e3 at rest)"),
            &mut buf,
        )?;
        read_vectors(&buf, &mut strain.nu);
    }
    if !strain.is_finite() {
        return Err(invalid(
            "`kappa` or `nu` holds NaN or infinity; strains must be finite",
        ));
    }
    Ok(strain)
}
