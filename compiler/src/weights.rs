//! Explicit synapses from NumPy files next to a netlist (`weights = "w.npz"`):
//!
//! - `.npy`: a dense matrix of shape (targets, sources) — row i holds the
//!   weights onto target i, as in Lava's `Dense` or a PyTorch `Linear`;
//!   zeros are not synapses.
//! - `.npz` written by `scipy.sparse.save_npz` (COO, CSR or CSC), rows
//!   being targets as above; every stored entry is a synapse.
//! - `.npz` with arrays `pre`, `post`, `weight` and optionally `delay`:
//!   one synapse per element.
//!
//! Any integer or float dtype is read. Sizes are checked against the
//! netlist's populations and bounded before anything is allocated.

use std::io::{Cursor, Read, Seek};
use std::path::Path;

use npyz::npz::NpzArchive;
use npyz::{NpyFile, TypeChar};

use crate::netlist::{ReadFile, Shape, Synapse, MAX_SYNAPSES};

/// Reads the synapses in `path` (through `read`) for a connection of `shape`.
/// Errors are sentences that name the file.
pub fn read(path: &Path, read: ReadFile, shape: &Shape) -> Result<Vec<Synapse>, String> {
    let name = path.display();
    let bytes = read(path).map_err(|e| format!("cannot read {name}: {e}"))?;
    let r = match path.extension().and_then(|e| e.to_str()) {
        Some("npy") => dense(NpyFile::new(Cursor::new(bytes)).map_err(|e| e.to_string()), shape),
        Some("npz") => npz(Cursor::new(bytes), shape),
        _ => Err("weights files are .npy (a dense matrix) or .npz (sparse or pre/post/weight arrays)".into()),
    };
    r.map_err(|e| format!("{name}: {e}"))
}

/// A dense (targets × sources) matrix; zero entries are not synapses.
fn dense<R: Read>(file: Result<NpyFile<R>, String>, shape: &Shape) -> Result<Vec<Synapse>, String> {
    let file = file?;
    let dims = file.shape().to_vec();
    let want = [u64::from(shape.post), u64::from(shape.pre)];
    if dims != want {
        return Err(format!(
            "a dense matrix of shape {dims:?}, but the connection needs (targets, sources) = ({}, {})",
            want[0], want[1]
        ));
    }
    let values = numbers(file, "the matrix")?;
    let mut out = Vec::new();
    for (k, &w) in values.iter().enumerate() {
        if w != 0.0 {
            let (post, pre) = ((k as u64 / want[1]) as f64, (k as u64 % want[1]) as f64);
            out.push(shape.synapse(pre, post, w, None).map_err(|e| format!("entry [{post}, {pre}]: {e}"))?);
        }
    }
    Ok(out)
}

fn npz<R: Read + Seek>(reader: R, shape: &Shape) -> Result<Vec<Synapse>, String> {
    let mut npz = NpzArchive::new(reader).map_err(|e| format!("not an .npz archive: {e}"))?;
    let names: Vec<String> = npz.array_names().map(String::from).collect();
    let has = |n: &str| names.iter().any(|x| x == n);
    if has("format") {
        return scipy_sparse(&mut npz, shape);
    }
    if has("pre") && has("post") && has("weight") {
        let pre = array(&mut npz, "pre")?;
        let post = array(&mut npz, "post")?;
        let weight = array(&mut npz, "weight")?;
        let delay = if has("delay") { Some(array(&mut npz, "delay")?) } else { None };
        let n = pre.len();
        if post.len() != n || weight.len() != n || delay.as_ref().is_some_and(|d| d.len() != n) {
            return Err("pre, post, weight (and delay) must have the same length".into());
        }
        return (0..n)
            .map(|k| {
                shape
                    .synapse(pre[k], post[k], weight[k], delay.as_ref().map(|d| d[k]))
                    .map_err(|e| format!("synapse {k}: {e}"))
            })
            .collect();
    }
    Err(format!(
        "holds arrays {names:?}; expected scipy.sparse.save_npz output (format, shape, data, …) or pre, post, weight[, delay]"
    ))
}

/// A scipy sparse matrix (rows are targets, columns sources).
fn scipy_sparse<R: Read + Seek>(npz: &mut NpzArchive<R>, shape: &Shape) -> Result<Vec<Synapse>, String> {
    let format = {
        let file = npz.by_name("format").map_err(|e| e.to_string())?.ok_or("no 'format' array")?;
        let bytes: Vec<u8> = match file.dtype() {
            npyz::DType::Plain(t) if t.type_char() == TypeChar::ByteStr => {
                file.into_vec::<Vec<u8>>().map_err(|e| e.to_string())?.concat()
            }
            npyz::DType::Plain(t) if t.type_char() == TypeChar::UnicodeStr => {
                file.into_vec::<String>().map_err(|e| e.to_string())?.concat().into_bytes()
            }
            d => return Err(format!("'format' has dtype {}; expected a string", d.descr())),
        };
        String::from_utf8_lossy(&bytes).trim_end_matches('\0').to_string()
    };
    let dims = array(npz, "shape")?;
    let want = [f64::from(shape.post), f64::from(shape.pre)];
    if dims != want {
        return Err(format!(
            "a sparse matrix of shape {dims:?}, but the connection needs (targets, sources) = ({}, {})",
            want[0], want[1]
        ));
    }
    let data = array(npz, "data")?;
    // (row, col) of every stored entry.
    let (rows, cols): (Vec<f64>, Vec<f64>) = match format.as_str() {
        "coo" => (array(npz, "row")?, array(npz, "col")?),
        "csr" | "csc" => {
            let indices = array(npz, "indices")?;
            let indptr = array(npz, "indptr")?;
            let major = if format == "csr" { want[0] } else { want[1] };
            if indptr.len() as f64 != major + 1.0 {
                return Err(format!(
                    "indptr has {} entries; a {format} matrix of this shape needs {}",
                    indptr.len(),
                    major + 1.0
                ));
            }
            let mut outer = Vec::with_capacity(indices.len());
            for (i, w) in indptr.windows(2).enumerate() {
                let (a, b) = (w[0], w[1]);
                if !(a <= b && b <= indices.len() as f64 && a.fract() == 0.0 && b.fract() == 0.0) {
                    return Err(format!("indptr[{i}..={}] = {a}, {b} is not a valid range of indices", i + 1));
                }
                outer.extend(std::iter::repeat_n(i as f64, (b - a) as usize));
            }
            if outer.len() != indices.len() {
                return Err("indptr does not cover every index".into());
            }
            if format == "csr" {
                (outer, indices)
            } else {
                (indices, outer)
            }
        }
        other => return Err(format!("scipy format '{other}' is not read; save it as coo, csr or csc")),
    };
    if rows.len() != data.len() || cols.len() != data.len() {
        return Err("the index arrays and data differ in length".into());
    }
    (0..data.len())
        .map(|k| {
            shape
                .synapse(cols[k], rows[k], data[k], None)
                .map_err(|e| format!("entry {k} [{}, {}]: {e}", rows[k], cols[k]))
        })
        .collect()
}

fn array<R: Read + Seek>(npz: &mut NpzArchive<R>, name: &str) -> Result<Vec<f64>, String> {
    let file = npz.by_name(name).map_err(|e| format!("'{name}': {e}"))?.ok_or_else(|| format!("no '{name}' array"))?;
    numbers(file, &format!("'{name}'"))
}

/// Every element of a numeric array, as f64 (integers up to 2^53 exactly).
fn numbers<R: Read>(file: NpyFile<R>, what: &str) -> Result<Vec<f64>, String> {
    if file.len() > MAX_SYNAPSES {
        return Err(format!("{what} has {} elements; at most {MAX_SYNAPSES} are read", file.len()));
    }
    let npyz::DType::Plain(t) = file.dtype() else {
        return Err(format!("{what} is a structured array; expected numbers"));
    };
    let size = t.size_field();
    let e = |e: std::io::Error| format!("{what}: {e}");
    let v: Vec<f64> = match (t.type_char(), size) {
        (TypeChar::Float, 4) => file.into_vec::<f32>().map_err(e)?.into_iter().map(f64::from).collect(),
        (TypeChar::Float, 8) => file.into_vec::<f64>().map_err(e)?,
        (TypeChar::Int, 1) => file.into_vec::<i8>().map_err(e)?.into_iter().map(f64::from).collect(),
        (TypeChar::Int, 2) => file.into_vec::<i16>().map_err(e)?.into_iter().map(f64::from).collect(),
        (TypeChar::Int, 4) => file.into_vec::<i32>().map_err(e)?.into_iter().map(f64::from).collect(),
        (TypeChar::Int, 8) => file.into_vec::<i64>().map_err(e)?.into_iter().map(|x| x as f64).collect(),
        (TypeChar::Uint, 1) => file.into_vec::<u8>().map_err(e)?.into_iter().map(f64::from).collect(),
        (TypeChar::Uint, 2) => file.into_vec::<u16>().map_err(e)?.into_iter().map(f64::from).collect(),
        (TypeChar::Uint, 4) => file.into_vec::<u32>().map_err(e)?.into_iter().map(f64::from).collect(),
        (TypeChar::Uint, 8) => file.into_vec::<u64>().map_err(e)?.into_iter().map(|x| x as f64).collect(),
        (TypeChar::Bool, 1) => {
            file.into_vec::<bool>().map_err(e)?.into_iter().map(|b| f64::from(u8::from(b))).collect()
        }
        _ => return Err(format!("{what} has dtype {}; expected integers or floats", t)),
    };
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::netlist::{Units, Weight};
    use npyz::WriterBuilder;
    use std::io::Write;

    fn shape(pre: u32, post: u32) -> Shape {
        Shape { pre, post, delay: 3, units: Units::Physical }
    }

    /// Writes one 1-D array into an archive being built.
    fn put<T: npyz::AutoSerialize + Copy, W: std::io::Write + std::io::Seek>(
        w: &mut npyz::npz::NpzWriter<W>,
        name: &str,
        v: &[T],
    ) {
        let mut a = w
            .array::<T>(name, Default::default())
            .unwrap()
            .default_dtype()
            .shape(&[v.len() as u64])
            .begin_nd()
            .unwrap();
        a.extend(v.iter().copied()).unwrap();
        a.finish().unwrap();
    }

    fn npz_bytes(ints: &[(&str, Vec<i64>)], floats: &[(&str, Vec<f64>)]) -> Vec<u8> {
        let mut buf = Cursor::new(Vec::new());
        {
            let mut w = npyz::npz::NpzWriter::new(&mut buf);
            ints.iter().for_each(|(name, v)| put(&mut w, name, v));
            floats.iter().for_each(|(name, v)| put(&mut w, name, v));
        }
        buf.into_inner()
    }

    /// A dense .npy of `shape` holding `values`.
    fn npy(shape: [u64; 2], values: &[f64]) -> Vec<u8> {
        let mut bytes = Vec::new();
        let mut w = npyz::WriteOptions::new().default_dtype().shape(&shape).writer(&mut bytes).begin_nd().unwrap();
        w.extend(values.iter().copied()).unwrap();
        w.finish().unwrap();
        bytes
    }

    #[test]
    fn dense_rows_are_targets_and_zeros_are_not_synapses() {
        let bytes = npy([2, 3], &[0.0, 0.5, 0.0, -1.0, 0.0, 0.0]);
        let s = dense(NpyFile::new(Cursor::new(bytes)).map_err(|e| e.to_string()), &shape(3, 2)).unwrap();
        assert_eq!(
            s,
            vec![
                Synapse { pre: 1, post: 0, weight: Weight::Float(0.5), delay: 3 },
                Synapse { pre: 0, post: 1, weight: Weight::Float(-1.0), delay: 3 }
            ]
        );
    }

    #[test]
    fn pre_post_weight_arrays_with_delays() {
        let bytes = npz_bytes(
            &[("pre", vec![0, 2]), ("post", vec![1, 0]), ("delay", vec![0, 7])],
            &[("weight", vec![0.25, -0.5])],
        );
        let s = npz(Cursor::new(bytes), &shape(3, 2)).unwrap();
        assert_eq!(s[1], Synapse { pre: 2, post: 0, weight: Weight::Float(-0.5), delay: 7 });
        assert_eq!(s[0].delay, 0);
    }

    #[test]
    fn bad_indices_and_shapes_are_refused_with_the_entry() {
        let bytes = npz_bytes(&[("pre", vec![0, 5]), ("post", vec![1, 0])], &[("weight", vec![0.25, -0.5])]);
        let e = npz(Cursor::new(bytes), &shape(3, 2)).unwrap_err();
        assert!(e.contains("synapse 1") && e.contains("pre index 5"), "{e}");
        let bytes = npy([3, 3], &[0.0; 9]);
        let e = dense(NpyFile::new(Cursor::new(bytes)).map_err(|e| e.to_string()), &shape(3, 2)).unwrap_err();
        assert!(e.contains("[3, 3]") && e.contains("(2, 3)"), "{e}");
        let mut junk = Vec::new();
        junk.write_all(b"PK\x03\x04 not really").unwrap();
        assert!(npz(Cursor::new(junk), &shape(3, 2)).unwrap_err().contains("not an .npz"));
    }
}
