//! The `.ev` time series: one row of global diagnostics per output step,
//! after one header line naming the columns in PHANTOM's style
//! (`# [01 time] [02 ekin] ...`), so `splash -ev` and numpy read it.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// An open `.ev` file; every row is flushed, so a run that stops leaves a
/// complete file of what it had done.
#[derive(Debug)]
pub struct EvWriter {
    path: PathBuf,
    out: BufWriter<File>,
    columns: usize,
}

impl EvWriter {
    /// Create (or truncate) `path` and write the header.
    pub fn create(path: &Path, names: &[&str]) -> std::io::Result<Self> {
        let mut out = BufWriter::new(File::create(path)?);
        let header: Vec<String> = names
            .iter()
            .enumerate()
            .map(|(i, name)| format!("[{:02} {:>12}]", i + 1, name))
            .collect();
        writeln!(out, "#{}", header.join(" "))?;
        out.flush()?;
        Ok(Self {
            path: path.to_path_buf(),
            out,
            columns: names.len(),
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Append one row (as many values as header names) and flush it.
    pub fn write_row(&mut self, values: &[f64]) -> std::io::Result<()> {
        debug_assert_eq!(values.len(), self.columns);
        let row: Vec<String> = values.iter().map(|v| format!("{v:18.10E}")).collect();
        writeln!(self.out, " {}", row.join(" "))?;
        self.out.flush()
    }
}

/// Read an `.ev` file back: the column names and the rows.
pub fn read(path: &Path) -> std::io::Result<(Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(path)?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    let names = header
        .split('[')
        .skip(1)
        .filter_map(|s| s.split(']').next())
        .map(|s| s.split_whitespace().nth(1).unwrap_or_default().to_string())
        .collect();
    let rows = lines
        .map(|l| {
            l.split_whitespace()
                .filter_map(|v| v.parse().ok())
                .collect()
        })
        .collect();
    Ok((names, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let dir = std::env::temp_dir().join(format!("phantom-rs-ev-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.ev");
        let mut ev = EvWriter::create(&path, &["time", "ekin"]).unwrap();
        ev.write_row(&[0.0, 1.5]).unwrap();
        ev.write_row(&[0.1, -2.25e-7]).unwrap();
        let (names, rows) = read(&path).unwrap();
        assert_eq!(names, vec!["time", "ekin"]);
        assert_eq!(rows, vec![vec![0.0, 1.5], vec![0.1, -2.25e-7]]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
