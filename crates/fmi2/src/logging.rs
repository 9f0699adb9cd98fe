//! Messages to the host's `fmi2CallbackLogger`, filtered by log category.
//!
//! Messages with status Discard, Error or Fatal are always passed on when the host gave a logger;
//! the others only when their category is enabled (`loggingOn` of `fmi2Instantiate`, then
//! `fmi2SetDebugLogging`).

use std::cell::Cell;
use std::ffi::{CStr, CString};

use crate::ffi::{CallbackLogger, ComponentEnvironment, Status};

/// A log category declared in `LogCategories`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Category {
    Events,
    StatusWarning,
    StatusDiscard,
    StatusError,
    StatusFatal,
}

/// The pseudo-category that stands for all others in `fmi2SetDebugLogging`.
pub(crate) const LOG_ALL: &str = "logAll";
pub(crate) const LOG_ALL_DESCRIPTION: &str = "all of the categories above";

impl Category {
    pub(crate) const ALL: [Category; 5] = [
        Category::Events,
        Category::StatusWarning,
        Category::StatusDiscard,
        Category::StatusError,
        Category::StatusFatal,
    ];

    pub(crate) const fn name(self) -> &'static CStr {
        match self {
            Category::Events => c"logEvents",
            Category::StatusWarning => c"logStatusWarning",
            Category::StatusDiscard => c"logStatusDiscard",
            Category::StatusError => c"logStatusError",
            Category::StatusFatal => c"logStatusFatal",
        }
    }

    pub(crate) const fn description(self) -> &'static str {
        match self {
            Category::Events => "life cycle of the instance and the model's informational messages",
            Category::StatusWarning => "messages of calls that return fmi2Warning",
            Category::StatusDiscard => "messages of calls that return fmi2Discard (always logged)",
            Category::StatusError => "messages of calls that return fmi2Error (always logged)",
            Category::StatusFatal => "messages of calls that return fmi2Fatal (always logged)",
        }
    }

    const fn index(self) -> usize {
        self as usize
    }

    /// The category of a message with this status.
    const fn of_status(status: Status) -> Category {
        match status {
            Status::Ok => Category::Events,
            Status::Warning => Category::StatusWarning,
            Status::Discard => Category::StatusDiscard,
            Status::Error => Category::StatusError,
            Status::Fatal => Category::StatusFatal,
        }
    }

    /// `Some(None)` for `logAll`, `None` for an unknown name.
    pub(crate) fn parse(name: &str) -> Option<Option<Category>> {
        if name == LOG_ALL {
            return Some(None);
        }
        Category::ALL
            .into_iter()
            .find(|c| c.name().to_bytes() == name.as_bytes())
            .map(Some)
    }

    pub(crate) fn declared_names() -> String {
        let mut names: Vec<&str> = Category::ALL
            .iter()
            .map(|c| c.name().to_str().unwrap_or_default())
            .collect();
        names.push(LOG_ALL);
        names.join(", ")
    }
}

#[derive(Clone, Debug)]
enum Sink {
    /// The host's callback (copied at instantiation); `None` for a NULL logger.
    Host {
        logger: Option<CallbackLogger>,
        environment: ComponentEnvironment,
    },
    /// No C host (tests of a model crate): print to stderr.
    Stderr,
}

/// The logger of one instance.
#[derive(Clone, Debug)]
pub(crate) struct Logger {
    sink: Sink,
    instance_name: CString,
    enabled: [bool; Category::ALL.len()],
    /// A message with status Warning was logged since [`Logger::take_warning`].
    warned: Cell<bool>,
}

/// `s` without NUL characters, as a C string.
pub(crate) fn c_string_lossy(s: &str) -> CString {
    CString::new(s.replace('\0', "\\0")).unwrap_or_default()
}

impl Logger {
    pub(crate) fn host(
        logger: Option<CallbackLogger>,
        environment: ComponentEnvironment,
        instance_name: &str,
        logging_on: bool,
    ) -> Logger {
        Logger::new(
            Sink::Host {
                logger,
                environment,
            },
            instance_name,
            logging_on,
        )
    }

    pub(crate) fn stderr(instance_name: &str) -> Logger {
        Logger::new(Sink::Stderr, instance_name, true)
    }

    fn new(sink: Sink, instance_name: &str, logging_on: bool) -> Logger {
        Logger {
            sink,
            instance_name: c_string_lossy(instance_name),
            enabled: [logging_on; Category::ALL.len()],
            warned: Cell::new(false),
        }
    }

    /// Enables or disables one category, or all of them for `None`.
    pub(crate) fn enable(&mut self, category: Option<Category>, on: bool) {
        match category {
            Some(category) => self.enabled[category.index()] = on,
            None => self.enabled = [on; Category::ALL.len()],
        }
    }

    /// Whether a warning was logged since the last call, and clears the flag.
    pub(crate) fn take_warning(&self) -> bool {
        self.warned.replace(false)
    }

    /// Passes `message` on with the category that belongs to `status`.
    pub(crate) fn log(&self, status: Status, message: &str) {
        let category = Category::of_status(status);
        if status == Status::Warning {
            self.warned.set(true);
        }
        let always = matches!(status, Status::Discard | Status::Error | Status::Fatal);
        if !(always || self.enabled[category.index()]) {
            return;
        }
        match &self.sink {
            Sink::Host {
                logger: Some(logger),
                environment,
            } => {
                let message = c_string_lossy(message);
                // SAFETY: the host's logger is called as the FMI 2.0 header declares it, with the
                // format "%s" and one C-string argument, so no '%' in the message is interpreted.
                unsafe {
                    logger(
                        *environment,
                        self.instance_name.as_ptr(),
                        status,
                        category.name().as_ptr(),
                        c"%s".as_ptr(),
                        message.as_ptr(),
                    )
                };
            }
            Sink::Host { logger: None, .. } => {}
            Sink::Stderr => {
                let name = self.instance_name.to_string_lossy();
                eprintln!(
                    "[{name}] {status:?} {}: {message}",
                    category.name().to_string_lossy()
                );
            }
        }
    }
}
