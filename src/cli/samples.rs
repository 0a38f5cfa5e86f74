//! Per-sample output: chosen observables at chosen times, one sample after the other in
//! sample order whatever order the worker threads finish them in (a reorder buffer), so the
//! file is a deterministic function of the run.

use noneq::engine::series::Series;
use noneq::plan::{PerSamplePlan, Plan};
use noneq::scene::SampleFormat;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

struct Pending {
    next: u64,
    waiting: BTreeMap<u64, String>,
    out: BufWriter<File>,
    error: Option<std::io::Error>,
}

/// Streams every sample's chosen values to DIR/samples.csv or DIR/samples.jsonl.
pub struct SampleWriter {
    plan: PerSamplePlan,
    names: Vec<String>,
    times: Vec<f64>,
    path: PathBuf,
    pending: Mutex<Pending>,
}

impl SampleWriter {
    /// A writer for the samples from `first` on (a shard's first sample), into `dir`; the
    /// file name carries the shard when `shard` is given.
    pub fn create(
        plan: &Plan,
        dir: &Path,
        first: u64,
        shard: Option<String>,
    ) -> std::io::Result<Option<Self>> {
        let Some(p) = plan.per_sample.clone() else {
            return Ok(None);
        };
        let ext = match p.format {
            SampleFormat::Csv => "csv",
            SampleFormat::JsonLines => "jsonl",
        };
        let name = match shard {
            Some(s) => format!("samples-{s}.{ext}"),
            None => format!("samples.{ext}"),
        };
        let path = dir.join(name);
        let mut out = BufWriter::new(File::create(&path)?);
        let names: Vec<String> = p
            .columns
            .iter()
            .map(|&k| plan.observables[k].name())
            .collect();
        if p.format == SampleFormat::Csv {
            writeln!(out, "sample,t,{}", names.join(","))?;
        }
        Ok(Some(SampleWriter {
            times: p.times.iter().map(|&k| plan.times[k]).collect(),
            plan: p,
            names,
            path,
            pending: Mutex::new(Pending {
                next: first,
                waiting: BTreeMap::new(),
                out,
                error: None,
            }),
        }))
    }

    fn format(&self, index: u64, s: &Series) -> String {
        let value = |k: usize, t: usize| s.values[k][t];
        match self.plan.format {
            SampleFormat::Csv => {
                let mut text = String::new();
                for (j, &t) in self.plan.times.iter().enumerate() {
                    let row: Vec<String> = self
                        .plan
                        .columns
                        .iter()
                        .map(|&k| format!("{:e}", value(k, t)))
                        .collect();
                    text.push_str(&format!("{index},{},{}\n", self.times[j], row.join(",")));
                }
                text
            }
            SampleFormat::JsonLines => {
                let mut obj = serde_json::Map::new();
                obj.insert("sample".into(), index.into());
                obj.insert("t".into(), serde_json::json!(self.times));
                for (name, &k) in self.names.iter().zip(&self.plan.columns) {
                    let v: Vec<f64> = self.plan.times.iter().map(|&t| value(k, t)).collect();
                    obj.insert(name.clone(), serde_json::json!(v));
                }
                format!("{}\n", serde_json::Value::Object(obj))
            }
        }
    }

    /// Take sample `index`; write it and every waiting successor once it is next in line.
    pub fn push(&self, index: u64, s: &Series) {
        let text = self.format(index, s);
        let mut p = self.pending.lock().expect("no writer panicked");
        p.waiting.insert(index, text);
        loop {
            let next = p.next;
            let Some(text) = p.waiting.remove(&next) else {
                break;
            };
            if p.error.is_none() {
                if let Err(e) = p.out.write_all(text.as_bytes()) {
                    p.error = Some(e);
                }
            }
            p.next += 1;
        }
    }

    /// Flush; the first write error, if any, naming the file.
    pub fn finish(self) -> Result<PathBuf, String> {
        let mut p = self.pending.into_inner().expect("no writer panicked");
        let err = p.error.take().or_else(|| p.out.flush().err());
        match err {
            Some(e) => Err(format!("{}: {e}", self.path.display())),
            None => Ok(self.path),
        }
    }
}
