//! The robots a program knows, by plugin type.

use crate::RobotPlugin;

/// The robot plugins a program (the `ilc` binary, a researcher's own) can run.
#[derive(Default)]
pub struct Registry {
    plugins: Vec<Box<dyn RobotPlugin>>,
}

impl Registry {
    /// No robots yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a robot plugin (a later one of the same name replaces the earlier).
    pub fn with(mut self, plugin: impl RobotPlugin + 'static) -> Self {
        self.plugins.retain(|p| p.name() != plugin.name());
        self.plugins.push(Box::new(plugin));
        self
    }

    /// The plugin named `name`.
    pub fn get(&self, name: &str) -> Option<&dyn RobotPlugin> {
        self.plugins.iter().find(|p| p.name() == name).map(|p| p.as_ref())
    }

    /// The registered names, in registration order.
    pub fn names(&self) -> Vec<&'static str> {
        self.plugins.iter().map(|p| p.name()).collect()
    }

    /// The registered plugins.
    pub fn plugins(&self) -> impl Iterator<Item = &dyn RobotPlugin> {
        self.plugins.iter().map(|p| p.as_ref())
    }
}
