//! Result files: streamed CSV and NPZ (one float64 array per channel) and
//! every other file, written under temporary names and renamed when
//! complete, so that a killed run never leaves a file that looks finished.

use anyhow::{Context, Result};
use geardyn::integrate::{Record, RecordSink};
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Writes a file through a temporary file and a rename, so that a killed run leaves no half file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

/// One sample of the mesh stiffness curve: a row of `mesh_stiffness.csv` and a point of its plot.
pub struct Sample {
    /// Pinion angle (rad).
    pub angle: f64,
    /// Mesh phase (-).
    pub phase: f64,
    /// Mesh stiffness (N/m).
    pub k_mesh: f64,
    /// Pairs in contact.
    pub pairs: usize,
    /// Stiffness of the pair that enters contact at angle 0, while in contact (N/m) (unscaled PEM).
    pub k_pair: Option<f64>,
}

/// All channel names, in file order ([`Record::CHANNELS`]).
pub fn channel_names() -> Vec<&'static str> {
    Record::CHANNELS.to_vec()
}

/// Length of the fixed NPY header we write (a multiple of 64).
const NPY_HEADER: usize = 128;

fn npy_header(n: u64) -> Vec<u8> {
    let dict = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({n},), }}");
    let mut h = Vec::with_capacity(NPY_HEADER);
    h.extend_from_slice(b"\x93NUMPY\x01\x00");
    let len = (NPY_HEADER - 10) as u16;
    h.extend_from_slice(&len.to_le_bytes());
    h.extend_from_slice(dict.as_bytes());
    while h.len() < NPY_HEADER - 1 {
        h.push(b' ');
    }
    h.push(b'\n');
    h
}

/// Streams records into `response.csv` and per-channel NPY files that become `response.npz`.
pub struct FileSink {
    dir: PathBuf,
    csv: BufWriter<File>,
    npy: Vec<BufWriter<File>>,
    rows: u64,
    /// Rows in which the flanks touch but the law's force pulls ([`geardyn::model::MeshState::tensile`]).
    tensile: u64,
    progress: Option<indicatif::ProgressBar>,
}

impl FileSink {
    /// Opens the temporary files in `dir`.
    pub fn create(dir: &Path, progress: Option<indicatif::ProgressBar>) -> Result<Self> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
        let tmp = dir.join(".partial");
        std::fs::create_dir_all(&tmp)?;
        let mut csv = BufWriter::new(File::create(tmp.join("response.csv"))?);
        writeln!(csv, "{}", channel_names().join(","))?;
        let mut npy = Vec::new();
        for name in channel_names() {
            let mut f = BufWriter::new(File::create(tmp.join(format!("{name}.npy")))?);
            f.write_all(&npy_header(0))?;
            npy.push(f);
        }
        Ok(FileSink {
            dir: dir.to_path_buf(),
            csv,
            npy,
            rows: 0,
            tensile: 0,
            progress,
        })
    }

    fn write(&mut self, r: &Record) -> std::io::Result<()> {
        let v = r.values();
        let mut line = String::with_capacity(400);
        for (i, x) in v.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            if i == 16 {
                line.push_str(&format!("{}", *x as i8));
            } else {
                line.push_str(&format!("{x:.12e}"));
            }
        }
        line.push('\n');
        self.csv.write_all(line.as_bytes())?;
        for (f, x) in self.npy.iter_mut().zip(v.iter()) {
            f.write_all(&x.to_le_bytes())?;
        }
        self.rows += 1;
        self.tensile += u64::from(r.mesh.tensile);
        Ok(())
    }

    /// The share of the rows so far in which the mesh law's force pulls (-).
    pub fn tensile_share(&self) -> f64 {
        self.tensile as f64 / self.rows.max(1) as f64
    }

    /// Completes the files: patches the NPY headers, zips them into response.npz and
    /// renames everything into place. Returns the number of rows.
    pub fn finish(mut self) -> Result<u64> {
        let tmp = self.dir.join(".partial");
        self.csv.flush()?;
        drop(self.csv);
        let names = channel_names();
        for f in self.npy.drain(..) {
            let mut file = f.into_inner().map_err(|e| e.into_error())?;
            file.seek(SeekFrom::Start(0))?;
            file.write_all(&npy_header(self.rows))?;
            file.sync_all()?;
        }
        let npz_tmp = tmp.join("response.npz");
        {
            let out = File::create(&npz_tmp)?;
            let mut zip = zip::ZipWriter::new(out);
            let opts = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Stored)
                .large_file(true);
            for name in &names {
                zip.start_file(format!("{name}.npy"), opts)?;
                let mut src = File::open(tmp.join(format!("{name}.npy")))?;
                std::io::copy(&mut src, &mut zip)?;
            }
            zip.finish()?;
        }
        std::fs::rename(&npz_tmp, self.dir.join("response.npz"))?;
        std::fs::rename(tmp.join("response.csv"), self.dir.join("response.csv"))?;
        std::fs::remove_dir_all(&tmp)?;
        Ok(self.rows)
    }
}

impl RecordSink for FileSink {
    fn record(&mut self, r: &Record) -> geardyn::Result<()> {
        self.write(r).map_err(|e| geardyn::Error::io(&self.dir, &e))
    }

    fn progress(&mut self, done: u64, total: u64) {
        if let Some(p) = &self.progress {
            p.set_length(total);
            p.set_position(done);
        }
    }
}

/// Writes named float64 columns as an NPZ archive (one `.npy` per column), atomically.
pub fn write_npz(path: &Path, columns: &[(String, Vec<f64>)]) -> Result<()> {
    let tmp = path.with_extension("partial");
    {
        let out = File::create(&tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
        let mut zip = zip::ZipWriter::new(out);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .large_file(true);
        for (name, data) in columns {
            zip.start_file(format!("{name}.npy"), opts)?;
            zip.write_all(&npy_header(data.len() as u64))?;
            for x in data {
                zip.write_all(&x.to_le_bytes())?;
            }
        }
        zip.finish()?;
    }
    std::fs::rename(&tmp, path)?;
    Ok(())
}
