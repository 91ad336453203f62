//! Reader for PHANTOM's native dump format (Fortran sequential unformatted
//! records with 4-byte length markers, tagged arrays; PHANTOM's
//! `docs/user-guide/dumpfile.rst`).
//!
//! Layout: a record of magic numbers (int 60769, real*8 60878, int 60878,
//! int 1, int 690706) that fixes byte order and precision; a 100-character
//! file identifier; the header as, for each of the eight data types (default
//! int, int*1, int*2, int*4, int*8, default real, real*4, real*8), a count,
//! the tags (16 characters each) and the values; then, for each block, the
//! number of array lengths, one (length, arrays-per-type) record each, and
//! every array as a tag record followed by a data record.

use sph_core::{Domain, FieldGroups, Particles, Vec3};
use std::path::Path;
use thiserror::Error;

/// Why a dump could not be read; names the file and the byte offset.
#[derive(Debug, Error)]
pub enum PhantomError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The file ends inside a record, or a record's markers disagree.
    #[error("{path}: truncated or corrupt record at byte {offset}: {what}")]
    Corrupt {
        /// File.
        path: String,
        /// Byte offset of the record.
        offset: usize,
        /// What is wrong.
        what: String,
    },
    /// The magic numbers are not PHANTOM's (another format, or big-endian / single precision).
    #[error("{path}: not a little-endian double-precision PHANTOM dump (magic numbers {found:?})")]
    NotPhantom {
        /// File.
        path: String,
        /// The integers found.
        found: Vec<i32>,
    },
}

/// The eight PHANTOM data types, in file order, with their sizes in bytes.
const TYPES: [(&str, usize); 8] = [
    ("int", 4),
    ("int*1", 1),
    ("int*2", 2),
    ("int*4", 4),
    ("int*8", 8),
    ("real", 8),
    ("real*4", 4),
    ("real*8", 8),
];

/// A header value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HeaderValue {
    /// Any integer type.
    Int(i64),
    /// Any real type.
    Real(f64),
}

/// One array of a block, converted to f64 (integers exactly, below 2^53).
#[derive(Debug, Clone, PartialEq)]
pub struct DumpArray {
    /// PHANTOM's tag, e.g. `x`, `h`, `Bx`.
    pub tag: String,
    /// The PHANTOM data type it was stored as (`real*4`, `int*8`, ...).
    pub stored_as: &'static str,
    /// The values.
    pub values: Vec<f64>,
}

/// A PHANTOM dump: file identifier, header and arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct PhantomDump {
    /// The 100-character file identifier (e.g. `FT:Phantom:2026.0.1: (hydro)`).
    pub file_id: String,
    /// Header entries in file order (tags can repeat, as `npartoftype`).
    pub header: Vec<(String, HeaderValue)>,
    /// Arrays of the particle block (the arrays of length `nparttot`).
    pub arrays: Vec<DumpArray>,
}

impl PhantomDump {
    /// The first header value with this tag, as f64.
    pub fn header_real(&self, tag: &str) -> Option<f64> {
        self.header
            .iter()
            .find(|(t, _)| t == tag)
            .map(|(_, v)| match v {
                HeaderValue::Int(i) => *i as f64,
                HeaderValue::Real(r) => *r,
            })
    }

    /// The first header value with this tag, as an integer (None for reals).
    pub fn header_int(&self, tag: &str) -> Option<i64> {
        self.header
            .iter()
            .find(|(t, _)| t == tag)
            .and_then(|(_, v)| match v {
                HeaderValue::Int(i) => Some(*i),
                HeaderValue::Real(_) => None,
            })
    }

    /// The particle array with this tag.
    pub fn array(&self, tag: &str) -> Option<&[f64]> {
        self.arrays
            .iter()
            .find(|a| a.tag == tag)
            .map(|a| a.values.as_slice())
    }
}

impl PhantomDump {
    /// The gas particles and their (periodic) domain: positions, velocities,
    /// masses (`massoftype`), h, and internal energy when the dump has `u`.
    /// The domain is the header's [xmin, xmax] x [ymin, ymax] x [zmin, zmax],
    /// periodic in every axis (PHANTOM's periodic builds write these bounds).
    pub fn gas_particles(&self) -> Result<(Domain, Particles), String> {
        let n = self
            .header_int("nparttot")
            .ok_or("the header has no nparttot")? as usize;
        let mass = self
            .header_real("massoftype")
            .ok_or("the header has no massoftype")?;
        let bound = |tag: &str| {
            self.header_real(tag)
                .ok_or(format!("the header has no {tag}"))
        };
        let min = Vec3::new(bound("xmin")?, bound("ymin")?, bound("zmin")?);
        let max = Vec3::new(bound("xmax")?, bound("ymax")?, bound("zmax")?);
        let domain = Domain::periodic(min, max).map_err(|e| e.to_string())?;
        let column = |tag: &str| {
            self.array(tag)
                .ok_or(format!("the dump has no `{tag}` array"))
        };
        let (x, y, z) = (column("x")?, column("y")?, column("z")?);
        let (vx, vy, vz) = (column("vx")?, column("vy")?, column("vz")?);
        let h = column("h")?;
        let u = self.array("u");
        let groups = FieldGroups {
            thermal: u.is_some(),
            ..FieldGroups::default()
        };
        let mut particles = Particles::new(n, groups);
        for i in 0..n {
            particles.position[i] = Vec3::new(x[i], y[i], z[i]);
            particles.velocity[i] = Vec3::new(vx[i], vy[i], vz[i]);
            particles.smoothing_length[i] = h[i];
        }
        particles.mass.fill(mass);
        if let (Some(t), Some(u)) = (particles.thermal_mut(), u) {
            t.internal_energy.copy_from_slice(u);
        }
        Ok((domain, particles))
    }
}

struct Records<'a> {
    path: &'a str,
    bytes: &'a [u8],
    offset: usize,
}

impl<'a> Records<'a> {
    fn next(&mut self) -> Result<&'a [u8], PhantomError> {
        let start = self.offset;
        let corrupt = |what: String| PhantomError::Corrupt {
            path: self.path.to_string(),
            offset: start,
            what,
        };
        let marker = |at: usize| -> Option<usize> {
            let b = self.bytes.get(at..at + 4)?;
            Some(i32::from_le_bytes([b[0], b[1], b[2], b[3]]).max(0) as usize)
        };
        let n = marker(start)
            .ok_or_else(|| corrupt("file ends before the record's length marker".into()))?;
        let data = self
            .bytes
            .get(start + 4..start + 4 + n)
            .ok_or_else(|| corrupt(format!("record of {n} bytes runs past the end of the file")))?;
        let end = marker(start + 4 + n)
            .ok_or_else(|| corrupt("file ends before the closing length marker".into()))?;
        if end != n {
            return Err(corrupt(format!("length markers disagree ({n} and {end})")));
        }
        self.offset = start + 8 + n;
        Ok(data)
    }

    fn int(&mut self) -> Result<i64, PhantomError> {
        let offset = self.offset;
        let data = self.next()?;
        match data.len() {
            4 => Ok(i32::from_le_bytes(data.try_into().expect("4 bytes")) as i64),
            8 => Ok(i64::from_le_bytes(data.try_into().expect("8 bytes"))),
            n => Err(PhantomError::Corrupt {
                path: self.path.to_string(),
                offset,
                what: format!("expected one integer, found a record of {n} bytes"),
            }),
        }
    }
}

fn decode(data: &[u8], type_index: usize) -> Vec<f64> {
    let size = TYPES[type_index].1;
    data.chunks_exact(size)
        .map(|c| match type_index {
            0 | 3 => i32::from_le_bytes(c.try_into().expect("4")) as f64,
            1 => c[0] as i8 as f64,
            2 => i16::from_le_bytes(c.try_into().expect("2")) as f64,
            4 => i64::from_le_bytes(c.try_into().expect("8")) as f64,
            6 => f32::from_le_bytes(c.try_into().expect("4")) as f64,
            _ => f64::from_le_bytes(c.try_into().expect("8")),
        })
        .collect()
}

fn tags(data: &[u8]) -> Vec<String> {
    data.chunks(16)
        .map(|c| String::from_utf8_lossy(c).trim().to_string())
        .collect()
}

/// Read a PHANTOM dump.
pub fn read(path: &Path) -> Result<PhantomDump, PhantomError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| PhantomError::Io {
        path: name.clone(),
        source,
    })?;
    parse(&name, &bytes)
}

/// Parse a PHANTOM dump held in memory (`name` appears in errors).
pub fn parse(name: &str, bytes: &[u8]) -> Result<PhantomDump, PhantomError> {
    let mut records = Records {
        path: name,
        bytes,
        offset: 0,
    };
    let magic = records.next()?;
    let ints: Vec<i32> = magic
        .chunks_exact(4)
        .map(|c| i32::from_le_bytes(c.try_into().expect("4")))
        .collect();
    let real = magic
        .get(4..12)
        .map(|b| f64::from_le_bytes(b.try_into().expect("8")));
    if magic.len() != 24
        || ints[0] != 60769
        || real != Some(60878.0)
        || ints[3] != 60878
        || ints[5] != 690706
    {
        return Err(PhantomError::NotPhantom {
            path: name.to_string(),
            found: ints,
        });
    }
    let file_id = String::from_utf8_lossy(records.next()?).trim().to_string();
    let mut header = Vec::new();
    for type_index in 0..TYPES.len() {
        let count = records.int()?;
        if count > 0 {
            let names = tags(records.next()?);
            let values = decode(records.next()?, type_index);
            for (tag, value) in names.into_iter().zip(values) {
                let value = if type_index >= 5 {
                    HeaderValue::Real(value)
                } else {
                    HeaderValue::Int(value as i64)
                };
                header.push((tag, value));
            }
        }
    }
    let dump = PhantomDump {
        file_id,
        header,
        arrays: Vec::new(),
    };
    let blocks = dump.header_int("nblocks").unwrap_or(1).max(1);
    let nparttot = dump.header_int("nparttot").unwrap_or(0) as usize;
    let mut arrays: Vec<DumpArray> = Vec::new();
    for _ in 0..blocks {
        let lengths = records.int()?;
        let mut layout = Vec::new();
        for _ in 0..lengths {
            let offset = records.offset;
            let data = records.next()?;
            if data.len() != 8 + 4 * TYPES.len() {
                return Err(PhantomError::Corrupt {
                    path: name.to_string(),
                    offset,
                    what: format!("array-length record of {} bytes, expected 40", data.len()),
                });
            }
            let n = i64::from_le_bytes(data[..8].try_into().expect("8")) as usize;
            let counts: Vec<usize> = data[8..]
                .chunks_exact(4)
                .map(|c| i32::from_le_bytes(c.try_into().expect("4")).max(0) as usize)
                .collect();
            layout.push((n, counts));
        }
        for (n, counts) in layout {
            for (type_index, &count) in counts.iter().enumerate() {
                for _ in 0..count {
                    let tag = tags(records.next()?).into_iter().next().unwrap_or_default();
                    let offset = records.offset;
                    let data = records.next()?;
                    if data.len() != n * TYPES[type_index].1 {
                        return Err(PhantomError::Corrupt {
                            path: name.to_string(),
                            offset,
                            what: format!(
                                "array `{tag}` holds {} bytes, expected {n} x {}",
                                data.len(),
                                TYPES[type_index].1
                            ),
                        });
                    }
                    // Keep the particle arrays (the block of nparttot); append
                    // further MPI blocks to the same arrays.
                    if n > 0 && (n == nparttot || blocks > 1) {
                        let values = decode(data, type_index);
                        match arrays.iter_mut().find(|a| a.tag == tag) {
                            Some(a) => a.values.extend(values),
                            None => arrays.push(DumpArray {
                                tag,
                                stored_as: TYPES[type_index].0,
                                values,
                            }),
                        }
                    }
                }
            }
        }
    }
    Ok(PhantomDump { arrays, ..dump })
}
