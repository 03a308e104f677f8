//! The `.wfm` text format of CANDIDE-3: `# VERTEX LIST:`, `# FACE LIST:`,
//! `# ANIMATION UNITS LIST:` and `# SHAPE UNITS LIST:` sections, each a count followed by
//! its items; a unit is introduced by comment lines (its name and, for FAP units, a FAPU
//! tag), then a count and `vertex dx dy dz` lines.

use std::path::Path;

use super::{CandideModel, FapUnit, Unit};
use crate::face::import::ImportError;

/// (vertex, displacement) pairs of one unit.
type Displacements = Vec<(usize, [f64; 3])>;

const FAPU_TAGS: [&str; 6] = ["IRISD", "ES", "ENS", "MNS", "MW", "AU"];

struct Lines<'a> {
    lines: Vec<(usize, &'a str)>,
    pos: usize,
    path: &'a Path,
}

impl<'a> Lines<'a> {
    fn err(&self, line: usize, message: String) -> ImportError {
        ImportError::Format {
            path: self.path.to_path_buf(),
            message: format!("line {line}: {message}"),
        }
    }

    /// Moves past the header line starting with `header`.
    fn seek(&mut self, header: &str) -> Result<(), ImportError> {
        match self.lines.iter().position(|(_, l)| l.starts_with(header)) {
            Some(p) => {
                self.pos = p + 1;
                Ok(())
            }
            None => Err(self.err(0, format!("no {header:?} section"))),
        }
    }

    /// Comment lines (without `#`) up to the next data line, and that data line.
    fn next(&mut self) -> Result<(Vec<&'a str>, usize, &'a str), ImportError> {
        let mut comments = Vec::new();
        while let Some(&(n, l)) = self.lines.get(self.pos) {
            self.pos += 1;
            if l.is_empty() {
                continue;
            }
            if let Some(c) = l.strip_prefix('#') {
                comments.push(c.trim());
                continue;
            }
            return Ok((comments, n, l));
        }
        Err(self.err(self.lines.len(), "file ends early".into()))
    }

    fn count(&mut self, what: &str) -> Result<(Vec<&'a str>, usize), ImportError> {
        let (c, n, l) = self.next()?;
        let k = l
            .parse::<usize>()
            .map_err(|_| self.err(n, format!("expected the number of {what}, found {l:?}")))?;
        if k > 100_000 {
            return Err(self.err(n, format!("implausible count {k}")));
        }
        Ok((c, k))
    }

    fn numbers(&mut self, k: usize, what: &str) -> Result<Vec<f64>, ImportError> {
        let (_, n, l) = self.next()?;
        let v: Result<Vec<f64>, _> = l.split_whitespace().map(str::parse::<f64>).collect();
        match v {
            Ok(v) if v.len() == k && v.iter().all(|x| x.is_finite()) => Ok(v),
            _ => Err(self.err(n, format!("expected {k} numbers for {what}, found {l:?}"))),
        }
    }

    fn unit(&mut self, n_vertices: usize) -> Result<(Vec<&'a str>, Displacements), ImportError> {
        let (comments, k) = self.count("unit displacements")?;
        let mut disp = Vec::with_capacity(k);
        for _ in 0..k {
            let line = self.lines.get(self.pos).map(|l| l.0).unwrap_or(0);
            let v = self.numbers(4, "a displacement (vertex dx dy dz)")?;
            if v[0] < 0.0 || v[0].fract() != 0.0 || v[0] as usize >= n_vertices {
                return Err(self.err(line, format!("vertex {} out of range ({n_vertices})", v[0])));
            }
            disp.push((v[0] as usize, [v[1], v[2], v[3]]));
        }
        Ok((comments, disp))
    }
}

/// Parses a FAP unit title such as `FAP 3 open_jaw` or `FAP10 raise_b_lip_lm`.
fn fap_title(s: &str) -> Option<(u8, String)> {
    let rest = s.strip_prefix("FAP")?.trim_start();
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    let fap: u8 = digits.parse().ok()?;
    let name = rest[digits.len()..].trim().to_string();
    Some((fap, name))
}

/// Parses `.wfm` text; `path` names the file in errors.
pub fn parse_wfm(text: &str, path: &Path) -> Result<CandideModel, ImportError> {
    let mut r = Lines {
        lines: text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .collect(),
        pos: 0,
        path,
    };
    r.seek("# VERTEX LIST")?;
    let (_, nv) = r.count("vertices")?;
    let mut vertices = Vec::with_capacity(nv);
    for _ in 0..nv {
        let v = r.numbers(3, "a vertex")?;
        vertices.push([v[0], v[1], v[2]]);
    }
    r.seek("# FACE LIST")?;
    let (_, nf) = r.count("faces")?;
    let mut triangles = Vec::with_capacity(nf);
    for _ in 0..nf {
        let line = r.lines.get(r.pos).map(|l| l.0).unwrap_or(0);
        let v = r.numbers(3, "a triangle")?;
        if v.iter()
            .any(|&i| i < 0.0 || i.fract() != 0.0 || i as usize >= nv)
        {
            return Err(r.err(line, format!("triangle {v:?} has a vertex outside 0..{nv}")));
        }
        triangles.push([v[0] as u32, v[1] as u32, v[2] as u32]);
    }
    r.seek("# ANIMATION UNITS LIST")?;
    let (_, na) = r.count("animation units")?;
    let mut action_units = Vec::new();
    let mut fap_units = Vec::new();
    for _ in 0..na {
        let line = r.lines.get(r.pos).map(|l| l.0).unwrap_or(0);
        let (comments, displacements) = r.unit(nv)?;
        let tag = comments
            .last()
            .filter(|c| FAPU_TAGS.contains(c))
            .map(|c| c.to_string());
        let title = comments
            .iter()
            .rev()
            .find(|c| !FAPU_TAGS.contains(c))
            .ok_or_else(|| r.err(line, "animation unit without a name".into()))?;
        match fap_title(title) {
            Some((fap, name)) => fap_units.push(FapUnit {
                fap,
                name,
                fapu: tag,
                displacements,
            }),
            None => action_units.push(Unit {
                name: title.to_string(),
                displacements,
            }),
        }
    }
    r.seek("# SHAPE UNITS LIST")?;
    let (_, ns) = r.count("shape units")?;
    let mut shape_units = Vec::with_capacity(ns);
    for _ in 0..ns {
        let line = r.lines.get(r.pos).map(|l| l.0).unwrap_or(0);
        let (comments, displacements) = r.unit(nv)?;
        let name = comments
            .last()
            .ok_or_else(|| r.err(line, "shape unit without a name".into()))?;
        shape_units.push(Unit {
            name: name.to_string(),
            displacements,
        });
    }
    Ok(CandideModel {
        vertices,
        triangles,
        action_units,
        fap_units,
        shape_units,
    })
}
