//! The log book of a verification or simulation: every run's logs, closed together with
//! each run's own verdicts.

use super::{LogConfig, RunLog, Written};
use crate::sim::Sample;
use crate::train::mechanism::Mechanism;
use std::path::{Path, PathBuf};

/// The logs of every run of one verification or simulation: runs add their logs as they
/// end (also when they fail); `finish` writes the verdicts into each and closes them.
pub struct LogBook {
    dir: PathBuf,
    every: usize,
    runs: std::sync::Mutex<Vec<(String, RunLog)>>,
    errors: std::sync::Mutex<Vec<String>>,
}

impl LogBook {
    /// A log book writing to `<config.dir>/<model>/`, checked writable now (before any
    /// simulation): the error names the directory.
    pub fn new(config: &LogConfig, model: &str) -> std::io::Result<LogBook> {
        let dir = config.model_dir(model).map_err(|e| {
            std::io::Error::other(format!("{}: {e}", config.dir.join(model).display()))
        })?;
        Ok(LogBook {
            dir,
            every: config.every,
            runs: Default::default(),
            errors: Default::default(),
        })
    }

    /// The directory the files go to.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Run `f` with an observer that logs run `name` of `mech`; the log is kept (whatever
    /// `f` returns) until [`LogBook::finish`].
    pub fn run<T>(
        &self,
        name: &str,
        mech: &Mechanism,
        f: impl FnOnce(&mut dyn FnMut(&Sample)) -> T,
    ) -> T {
        let mut log = match RunLog::create(&self.dir, name, mech, self.every) {
            Ok(l) => Some(l),
            Err(e) => {
                self.errors.lock().expect("errors").push(e.to_string());
                None
            }
        };
        let mut failed = None;
        let out = f(&mut |s: &Sample| {
            if let Some(l) = log.as_mut()
                && failed.is_none()
                && let Err(e) = l.record(s)
            {
                failed = Some(e.to_string());
            }
        });
        if let Some(e) = failed {
            self.errors.lock().expect("errors").push(e);
        }
        if let Some(l) = log {
            self.runs.lock().expect("runs").push((name.to_string(), l));
        }
        out
    }

    /// Write a file of the whole verification into the log directory (`<dir>/<name>`, an
    /// image whose encoder goes by the extension): drawn to `<stem>.partial.<ext>` first
    /// and renamed, so nothing half-written is left; an error is kept for
    /// [`LogBook::finish`]. Returns the path written.
    pub fn file(
        &self,
        name: &str,
        write: impl FnOnce(&Path) -> Result<(), String>,
    ) -> Option<PathBuf> {
        let path = self.dir.join(name);
        let partial = path.with_extension(format!(
            "partial.{}",
            path.extension().and_then(|e| e.to_str()).unwrap_or("tmp")
        ));
        let done = write(&partial)
            .and_then(|()| std::fs::rename(&partial, &path).map_err(|e| e.to_string()));
        match done {
            Ok(()) => Some(path),
            Err(e) => {
                let _ = std::fs::remove_file(&partial);
                self.errors
                    .lock()
                    .expect("errors")
                    .push(format!("{}: {e}", path.display()));
                None
            }
        }
    }

    /// Close every run's files with that run's verdicts (`verdicts(run)` gives the JSON
    /// and the text); runs in name order. Returns what was written, or every error met
    /// while logging.
    pub fn finish(
        self,
        verdicts: &(dyn Fn(&str) -> (String, String) + Sync),
    ) -> Result<Vec<(String, Written)>, String> {
        let mut runs = self.runs.into_inner().expect("runs");
        runs.sort_by(|a, b| a.0.cmp(&b.0));
        let mut errors = self.errors.into_inner().expect("errors");
        // Closing draws the plot and flushes the recording: on every core.
        let results = crate::parallel(
            runs.into_iter()
                .map(|(name, log)| {
                    move || {
                        let title = format!("{} — {name}", log.mech.name);
                        let (json, text) = verdicts(&name);
                        let w = log.finish(&json, &text, &title);
                        (name, w)
                    }
                })
                .collect(),
        );
        let mut written = Vec::new();
        for (name, w) in results {
            match w {
                Ok(w) => written.push((name, w)),
                Err(e) => errors.push(e.to_string()),
            }
        }
        if errors.is_empty() {
            Ok(written)
        } else {
            Err(errors.join("; "))
        }
    }
}
