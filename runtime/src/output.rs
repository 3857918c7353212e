//! HDF5 output (one file per run), the XDMF side file for ParaView, and checkpoints.
//!
//! Layout of a run file:
//! ```text
//! /                      attrs: scene (text), source, seed, grainflow_version
//! /time   [frames]       s, simulated time of each frame
//! /step   [frames]       coupling-window index of each frame
//! /<actor>/<port>        a scalar field: [frames]; a vector field: [frames, len]
//! /<actor>/<port>/       a per-particle or contact field: a group of column datasets
//!     offset [frames], count [frames]    rows of frame k are offset[k] .. offset[k]+count[k]
//!     value [rows] | value [rows, 3|9]   (scalar / vector / tensor on particles)
//!     id, position, radius, velocity     (particles)
//!     a, b, point, normal, tangent, force (contacts; a, b: particle id, or -(wall+1))
//! /timing/               wall-clock figures only (never compare these between runs)
//! ```
//! Every dataset carries `unit` and `kind` attributes. Frames are flushed as they are written.

use crate::field::{Field, FieldData, FieldKind};
use crate::time::Time;
use hdf5::types::VarLenUnicode;
use std::path::{Path, PathBuf};

/// Output error (I/O or HDF5), as text with the file name.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{0}")]
pub struct OutputError(pub String);

fn h5e<'a>(path: &'a Path, what: &str) -> impl Fn(hdf5::Error) -> OutputError + 'a {
    let what = what.to_string();
    move |e| OutputError(format!("{}: {what}: {e}", path.display()))
}

/// One field to write: component, port, kind and unit.
#[derive(Clone, Debug)]
pub struct OutField {
    pub component: String,
    pub port: String,
    pub kind: FieldKind,
    pub unit: String,
}

impl OutField {
    pub fn key(&self) -> String {
        format!("{}.{}", self.component, self.port)
    }
}

struct Column {
    ds: hdf5::Dataset,
    /// Components per row; 0 for a 1-D dataset.
    ncomp: usize,
    rows: usize,
}

impl Column {
    fn create(g: &hdf5::Group, name: &str, ncomp: usize, int: bool) -> hdf5::Result<Column> {
        let ds = match (ncomp, int) {
            (0, false) => g.new_dataset::<f64>().chunk(4096).shape(0..).create(name)?,
            (0, true) => g.new_dataset::<i64>().chunk(4096).shape(0..).create(name)?,
            (n, _) => g
                .new_dataset::<f64>()
                .chunk((1024.max(4096 / n), n))
                .shape((0.., n))
                .create(name)?,
        };
        Ok(Column { ds, ncomp, rows: 0 })
    }

    fn open(g: &hdf5::Group, name: &str, keep_rows: usize) -> hdf5::Result<Column> {
        let ds = g.dataset(name)?;
        let shape = ds.shape();
        let ncomp = if shape.len() == 2 { shape[1] } else { 0 };
        let rows = keep_rows.min(shape[0]);
        if ncomp == 0 {
            ds.resize(rows)?;
        } else {
            ds.resize((rows, ncomp))?;
        }
        Ok(Column { ds, ncomp, rows })
    }

    fn append_f64(&mut self, data: &[f64]) -> hdf5::Result<()> {
        let n = data.len().checked_div(self.ncomp).unwrap_or(data.len());
        let (a, b) = (self.rows, self.rows + n);
        if self.ncomp == 0 {
            self.ds.resize(b)?;
            self.ds.write_slice(data, a..b)?;
        } else {
            self.ds.resize((b, self.ncomp))?;
            let arr = ndarray::ArrayView2::from_shape((n, self.ncomp), data)
                .map_err(|e| hdf5::Error::from(e.to_string()))?;
            self.ds.write_slice(arr, (a..b, ..))?;
        }
        self.rows = b;
        Ok(())
    }

    fn append_i64(&mut self, data: &[i64]) -> hdf5::Result<()> {
        let (a, b) = (self.rows, self.rows + data.len());
        self.ds.resize(b)?;
        self.ds.write_slice(data, a..b)?;
        self.rows = b;
        Ok(())
    }
}

/// The column datasets of one field.
struct FieldWriter {
    spec: OutField,
    /// offset, count (for per-row fields) then the data columns, in `columns_of` order.
    cols: Vec<Column>,
    /// Vector fields: their length, fixed at the first frame.
    vec_len: Option<usize>,
}

/// Column names, components and integer-ness of a per-row field kind.
fn columns_of(kind: FieldKind) -> &'static [(&'static str, usize, bool)] {
    match kind {
        FieldKind::ScalarOnParticles => &[("value", 0, false)],
        FieldKind::VectorOnParticles => &[("value", 3, false)],
        FieldKind::TensorOnParticles => &[("value", 9, false)],
        FieldKind::Particles => &[
            ("id", 0, true),
            ("position", 3, false),
            ("radius", 0, false),
            ("velocity", 3, false),
        ],
        FieldKind::Contacts => &[
            ("a", 0, true),
            ("b", 0, true),
            ("point", 3, false),
            ("normal", 3, false),
            ("tangent", 3, false),
            ("force", 3, false),
        ],
        FieldKind::Scalar | FieldKind::Vector => &[],
    }
}

fn flat3(v: &[[f64; 3]]) -> Vec<f64> {
    v.iter().flatten().copied().collect()
}

/// Writes the run file and its XDMF side file.
pub struct RunFile {
    path: PathBuf,
    file: hdf5::File,
    time: Column,
    step: Column,
    fields: Vec<FieldWriter>,
    frames: usize,
    times: Vec<f64>,
    /// Rows per frame of each particle field, for the XDMF file.
    particle_rows: Vec<Vec<(usize, usize)>>,
}

fn set_str_attr(loc: &hdf5::Location, name: &str, value: &str) -> hdf5::Result<()> {
    let v: VarLenUnicode = value
        .replace('\0', " ")
        .parse()
        .map_err(|e| hdf5::Error::from(format!("{e:?}")))?;
    if loc.attr(name).is_ok() {
        loc.delete_attr(name)?;
    }
    loc.new_attr::<VarLenUnicode>()
        .create(name)?
        .write_scalar(&v)
}

/// Reads a string attribute.
pub fn read_str_attr(loc: &hdf5::Location, name: &str) -> hdf5::Result<String> {
    let v: VarLenUnicode = loc.attr(name)?.read_scalar()?;
    Ok(v.as_str().to_string())
}

impl RunFile {
    /// Creates a new run file, truncating any existing file of that name.
    pub fn create(
        path: &Path,
        root_attrs: &[(&str, String)],
        fields: &[OutField],
    ) -> Result<RunFile, OutputError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| {
                OutputError(format!("{}: cannot create directory: {e}", dir.display()))
            })?;
        }
        let file = hdf5::File::create(path).map_err(h5e(path, "cannot create the output file"))?;
        let mk = || -> hdf5::Result<RunFile> {
            for (k, v) in root_attrs {
                set_str_attr(&file, k, v)?;
            }
            let root = file.as_group()?;
            let time = Column::create(&root, "time", 0, false)?;
            set_str_attr(&time.ds, "unit", "s")?;
            let step = Column::create(&root, "step", 0, true)?;
            set_str_attr(&step.ds, "unit", "1")?;
            let mut writers = Vec::new();
            for f in fields {
                let g = match file.group(&f.component) {
                    Ok(g) => g,
                    Err(_) => file.create_group(&f.component)?,
                };
                let mut cols = Vec::new();
                match f.kind {
                    FieldKind::Scalar => {
                        let c = Column::create(&g, &f.port, 0, false)?;
                        set_str_attr(&c.ds, "unit", &f.unit)?;
                        set_str_attr(&c.ds, "kind", f.kind.name())?;
                        cols.push(c);
                    }
                    FieldKind::Vector => {} // created at the first frame, when its length is known
                    kind => {
                        let fg = g.create_group(&f.port)?;
                        set_str_attr(&fg, "unit", &f.unit)?;
                        set_str_attr(&fg, "kind", kind.name())?;
                        cols.push(Column::create(&fg, "offset", 0, true)?);
                        cols.push(Column::create(&fg, "count", 0, true)?);
                        for (name, n, int) in columns_of(kind) {
                            cols.push(Column::create(&fg, name, *n, *int)?);
                        }
                    }
                }
                writers.push(FieldWriter {
                    spec: f.clone(),
                    cols,
                    vec_len: None,
                });
            }
            Ok(RunFile {
                path: path.to_path_buf(),
                file: file.clone(),
                time,
                step,
                particle_rows: vec![Vec::new(); writers.len()],
                fields: writers,
                frames: 0,
                times: Vec::new(),
            })
        };
        let rf = mk().map_err(h5e(path, "cannot lay out the output file"))?;
        rf.file.flush().map_err(h5e(path, "flush"))?;
        Ok(rf)
    }

    /// Reopens a run file to continue it after `frames` frames (later frames are dropped).
    pub fn reopen(path: &Path, fields: &[OutField], frames: usize) -> Result<RunFile, OutputError> {
        let file = hdf5::File::open_rw(path)
            .map_err(h5e(path, "cannot reopen the output file to resume"))?;
        let mk = || -> hdf5::Result<RunFile> {
            let root = file.as_group()?;
            let time = Column::open(&root, "time", frames)?;
            let times: Vec<f64> = time.ds.read_raw()?;
            let step = Column::open(&root, "step", frames)?;
            let mut writers = Vec::new();
            let mut particle_rows = Vec::new();
            for f in fields {
                let g = file.group(&f.component)?;
                let mut cols = Vec::new();
                let mut vec_len = None;
                let mut rows_list = Vec::new();
                match f.kind {
                    FieldKind::Scalar => cols.push(Column::open(&g, &f.port, frames)?),
                    FieldKind::Vector => {
                        if g.link_exists(&f.port) {
                            let c = Column::open(&g, &f.port, frames)?;
                            vec_len = Some(c.ncomp);
                            cols.push(c);
                        }
                    }
                    kind => {
                        let fg = g.group(&f.port)?;
                        let off = Column::open(&fg, "offset", frames)?;
                        let cnt = Column::open(&fg, "count", frames)?;
                        let offs: Vec<i64> = off.ds.read_raw()?;
                        let cnts: Vec<i64> = cnt.ds.read_raw()?;
                        let rows = offs
                            .last()
                            .zip(cnts.last())
                            .map(|(o, c)| (o + c) as usize)
                            .unwrap_or(0);
                        rows_list = offs
                            .iter()
                            .zip(&cnts)
                            .map(|(o, c)| (*o as usize, *c as usize))
                            .collect();
                        cols.push(off);
                        cols.push(cnt);
                        for (name, _, _) in columns_of(kind) {
                            cols.push(Column::open(&fg, name, rows)?);
                        }
                    }
                }
                particle_rows.push(rows_list);
                writers.push(FieldWriter {
                    spec: f.clone(),
                    cols,
                    vec_len,
                });
            }
            if file.link_exists("timing") {
                file.unlink("timing")?;
            }
            Ok(RunFile {
                path: path.to_path_buf(),
                file: file.clone(),
                time,
                step,
                fields: writers,
                frames,
                times,
                particle_rows,
            })
        };
        mk().map_err(h5e(path, "cannot resume the output file"))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Appends one frame: `values[i]` is the current value of `fields[i]`. Flushes the file.
    pub fn write_frame(
        &mut self,
        t: Time,
        step: u64,
        values: &[&Field],
    ) -> Result<(), OutputError> {
        let path = self.path.clone();
        let r = (|| -> hdf5::Result<()> {
            for (i, (w, f)) in self.fields.iter_mut().zip(values).enumerate() {
                write_field(&self.file, w, f, &mut self.particle_rows[i])?;
            }
            self.time.append_f64(&[t.secs()])?;
            self.step.append_i64(&[step as i64])?;
            self.file.flush()
        })();
        r.map_err(h5e(&path, "cannot write a frame"))?;
        self.frames += 1;
        self.times.push(t.secs());
        self.write_xdmf()
    }

    /// Writes wall-clock figures under `/timing` (kept apart so physics datasets compare bit for bit).
    pub fn write_timing(
        &self,
        rows: &[(String, f64, u64, u64)],
        total_wall_s: f64,
    ) -> Result<(), OutputError> {
        let r = (|| -> hdf5::Result<()> {
            let g = if self.file.link_exists("timing") {
                self.file.group("timing")?
            } else {
                self.file.create_group("timing")?
            };
            set_str_attr(&g, "unit", "s")?;
            g.new_attr::<f64>()
                .create("total_wall_s")?
                .write_scalar(&total_wall_s)?;
            for (name, wall, windows, substeps) in rows {
                let a = g.create_group(name)?;
                a.new_attr::<f64>().create("wall_s")?.write_scalar(wall)?;
                a.new_attr::<u64>()
                    .create("windows")?
                    .write_scalar(windows)?;
                a.new_attr::<u64>()
                    .create("substeps")?
                    .write_scalar(substeps)?;
            }
            self.file.flush()
        })();
        r.map_err(h5e(&self.path, "cannot write /timing"))
    }

    /// The XDMF file beside the run file: one temporal collection per actor with a particle field,
    /// each frame a Polyvertex grid whose attributes are that actor's per-particle fields.
    fn write_xdmf(&self) -> Result<(), OutputError> {
        let h5name = self
            .path
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut x = String::from("<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n<Domain>\n");
        let mut any = false;
        for (pi, pw) in self.fields.iter().enumerate() {
            if pw.spec.kind != FieldKind::Particles {
                continue;
            }
            any = true;
            let comp = &pw.spec.component;
            let base = format!("{comp}/{}", pw.spec.port);
            x.push_str(&format!(
                "<Grid Name=\"{comp}\" GridType=\"Collection\" CollectionType=\"Temporal\">\n"
            ));
            for (k, &(off, cnt)) in self.particle_rows[pi].iter().enumerate() {
                let t = self.times.get(k).copied().unwrap_or(0.0);
                x.push_str(&format!(
                    "<Grid Name=\"{comp}_{k}\" GridType=\"Uniform\">\n<Time Value=\"{t:e}\"/>\n"
                ));
                x.push_str(&format!(
                    "<Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{cnt}\"/>\n"
                ));
                x.push_str("<Geometry GeometryType=\"XYZ\">\n");
                x.push_str(&hyperslab(
                    &h5name,
                    &format!("{base}/position"),
                    off,
                    cnt,
                    3,
                    pw.cols[3].rows,
                ));
                x.push_str("</Geometry>\n");
                // (name, dataset, components, dataset rows, this frame's first row)
                let mut attrs: Vec<(String, String, usize, usize, usize)> = vec![
                    (
                        "radius".into(),
                        format!("{base}/radius"),
                        0,
                        pw.cols[4].rows,
                        off,
                    ),
                    (
                        "velocity".into(),
                        format!("{base}/velocity"),
                        3,
                        pw.cols[5].rows,
                        off,
                    ),
                ];
                for (fi, fw) in self.fields.iter().enumerate() {
                    if fw.spec.component != *comp || fi == pi {
                        continue;
                    }
                    let n = match fw.spec.kind {
                        FieldKind::ScalarOnParticles => 0,
                        FieldKind::VectorOnParticles => 3,
                        FieldKind::TensorOnParticles => 9,
                        _ => continue,
                    };
                    // A per-particle field of the same actor with one value per particle this frame
                    // (its own rows: it may have started at another frame).
                    if let Some(&(o, _)) = self.particle_rows[fi].get(k).filter(|r| r.1 == cnt) {
                        attrs.push((
                            fw.spec.port.clone(),
                            format!("{comp}/{}/value", fw.spec.port),
                            n,
                            fw.cols[2].rows,
                            o,
                        ));
                    }
                }
                for (name, ds, n, total, first) in attrs {
                    let ty = match n {
                        0 => "Scalar",
                        3 => "Vector",
                        _ => "Tensor",
                    };
                    x.push_str(&format!(
                        "<Attribute Name=\"{name}\" AttributeType=\"{ty}\" Center=\"Node\">\n"
                    ));
                    x.push_str(&hyperslab(&h5name, &ds, first, cnt, n, total));
                    x.push_str("</Attribute>\n");
                }
                x.push_str("</Grid>\n");
            }
            x.push_str("</Grid>\n");
        }
        x.push_str("</Domain>\n</Xdmf>\n");
        if !any {
            return Ok(());
        }
        let xp = self.path.with_extension("xmf");
        let tmp = self.path.with_extension("xmf.tmp");
        std::fs::write(&tmp, x)
            .and_then(|_| std::fs::rename(&tmp, &xp))
            .map_err(|e| OutputError(format!("{}: {e}", xp.display())))
    }
}

fn hyperslab(h5: &str, ds: &str, off: usize, cnt: usize, ncomp: usize, total: usize) -> String {
    let (dims, start, stride, count, full) = if ncomp == 0 {
        (
            format!("{cnt}"),
            format!("{off}"),
            "1".to_string(),
            format!("{cnt}"),
            format!("{total}"),
        )
    } else {
        (
            format!("{cnt} {ncomp}"),
            format!("{off} 0"),
            "1 1".to_string(),
            format!("{cnt} {ncomp}"),
            format!("{total} {ncomp}"),
        )
    };
    format!(
        "<DataItem ItemType=\"HyperSlab\" Dimensions=\"{dims}\" Type=\"HyperSlab\">\n\
<DataItem Dimensions=\"3 {}\" Format=\"XML\">{start} {stride} {count}</DataItem>\n\
<DataItem Dimensions=\"{full}\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">{h5}:/{ds}</DataItem>\n</DataItem>\n",
        if ncomp == 0 { 1 } else { 2 }
    )
}

fn write_field(
    file: &hdf5::File,
    w: &mut FieldWriter,
    f: &Field,
    rows_log: &mut Vec<(usize, usize)>,
) -> hdf5::Result<()> {
    if f.kind() != w.spec.kind {
        return Err(hdf5::Error::from(format!(
            "field {} changed kind from {} to {}",
            w.spec.key(),
            w.spec.kind.name(),
            f.kind().name()
        )));
    }
    let per_row =
        |w: &mut FieldWriter, n: usize, rows_log: &mut Vec<(usize, usize)>| -> hdf5::Result<()> {
            let off = w.cols[2].rows;
            w.cols[0].append_i64(&[off as i64])?;
            w.cols[1].append_i64(&[n as i64])?;
            rows_log.push((off, n));
            Ok(())
        };
    match &f.data {
        FieldData::Scalar(x) => w.cols[0].append_f64(&[*x])?,
        FieldData::Vector(v) => {
            if w.vec_len.is_none() {
                let g = file.group(&w.spec.component)?;
                let c = Column::create(&g, &w.spec.port, v.len().max(1), false)?;
                set_str_attr(&c.ds, "unit", &w.spec.unit)?;
                set_str_attr(&c.ds, "kind", w.spec.kind.name())?;
                w.cols.push(c);
                w.vec_len = Some(v.len().max(1));
            }
            if Some(v.len().max(1)) != w.vec_len {
                return Err(hdf5::Error::from(format!(
                    "vector field {} changed length",
                    w.spec.key()
                )));
            }
            let mut v = v.clone();
            v.resize(w.vec_len.unwrap_or(1), f64::NAN);
            w.cols[0].append_f64(&v)?;
        }
        FieldData::ScalarOnParticles(v) => {
            per_row(w, v.len(), rows_log)?;
            w.cols[2].append_f64(v)?;
        }
        FieldData::VectorOnParticles(v) => {
            per_row(w, v.len(), rows_log)?;
            w.cols[2].append_f64(&flat3(v))?;
        }
        FieldData::TensorOnParticles(v) => {
            per_row(w, v.len(), rows_log)?;
            w.cols[2].append_f64(&v.iter().flatten().copied().collect::<Vec<_>>())?;
        }
        FieldData::Particles(p) => {
            per_row(w, p.positions.len(), rows_log)?;
            w.cols[2].append_i64(&p.ids.iter().map(|&i| i as i64).collect::<Vec<_>>())?;
            w.cols[3].append_f64(&flat3(&p.positions))?;
            w.cols[4].append_f64(&p.radii)?;
            let mut vel = p.velocities.clone();
            vel.resize(p.positions.len(), [0.0; 3]);
            w.cols[5].append_f64(&flat3(&vel))?;
        }
        FieldData::Contacts(c) => {
            per_row(w, c.a.len(), rows_log)?;
            w.cols[2].append_i64(&c.a.iter().map(|b| b.code()).collect::<Vec<_>>())?;
            w.cols[3].append_i64(&c.b.iter().map(|b| b.code()).collect::<Vec<_>>())?;
            w.cols[4].append_f64(&flat3(&c.points))?;
            w.cols[5].append_f64(&flat3(&c.normals))?;
            w.cols[6].append_f64(&flat3(&c.tangents))?;
            w.cols[7].append_f64(&flat3(&c.forces))?;
        }
    }
    Ok(())
}

/// Everything a resumed run needs, bit for bit.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct Checkpoint {
    pub scene_text: String,
    pub scene_source: String,
    pub overrides: Vec<String>,
    pub time: Time,
    pub windows: u64,
    pub rejected: u64,
    pub frames: u64,
    pub output: Option<String>,
    /// Per actor: name, state snapshot, and the inputs it held (postcard-encoded `Vec<(port, Field)>`).
    pub actors: Vec<(String, Vec<u8>, Vec<u8>)>,
    pub couplers: Vec<(String, Vec<u8>)>,
    /// Check values captured before the checkpoint (check name, value).
    pub captured: Vec<(String, f64)>,
}

impl Checkpoint {
    /// Writes the checkpoint as an HDF5 file: attributes for the small items, one `u8` dataset per
    /// state blob, plus the whole record as `/record` (postcard) from which it is read back.
    pub fn write(&self, path: &Path) -> Result<(), OutputError> {
        let tmp = path.with_extension("h5.tmp");
        let r = (|| -> hdf5::Result<()> {
            let f = hdf5::File::create(&tmp)?;
            set_str_attr(&f, "scene", &self.scene_text)?;
            set_str_attr(&f, "source", &self.scene_source)?;
            f.new_attr::<f64>()
                .create("time")?
                .write_scalar(&self.time.secs())?;
            f.new_attr::<i64>()
                .create("time_ticks")?
                .write_scalar(&self.time.0)?;
            f.new_attr::<u64>()
                .create("windows")?
                .write_scalar(&self.windows)?;
            f.new_attr::<u64>()
                .create("frames")?
                .write_scalar(&self.frames)?;
            let rec = postcard::to_stdvec(self).map_err(|e| hdf5::Error::from(e.to_string()))?;
            f.new_dataset_builder().with_data(&rec).create("record")?;
            let g = f.create_group("actors")?;
            for (name, snap, _) in &self.actors {
                g.new_dataset_builder()
                    .with_data(snap)
                    .create(name.as_str())?;
            }
            f.flush()
        })();
        r.map_err(h5e(&tmp, "cannot write the checkpoint"))?;
        std::fs::rename(&tmp, path).map_err(|e| OutputError(format!("{}: {e}", path.display())))
    }

    pub fn read(path: &Path) -> Result<Checkpoint, OutputError> {
        let f = hdf5::File::open(path).map_err(h5e(path, "cannot open the checkpoint"))?;
        let rec: Vec<u8> = f
            .dataset("record")
            .and_then(|d| d.read_raw())
            .map_err(h5e(path, "not a grainflow checkpoint (no /record)"))?;
        postcard::from_bytes(&rec).map_err(|e| {
            OutputError(format!(
                "{}: corrupt checkpoint record: {e}",
                path.display()
            ))
        })
    }
}
