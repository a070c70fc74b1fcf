//! The modeller's grouping of a scene's shapes, as the file gives it: a plain tree of groups.
//! The renderer turns it into the scene-graph builder's input where it calls the builder.

/// The groups of a scene file (glTF nodes, OBJ objects and groups): a forest whose nodes
/// name their child groups and the shapes they hold themselves.
///
/// ```
/// use bvhrender::scene::SceneHierarchy;
/// // A root with two groups: shapes 0–2, and 3–4.
/// let mut h = SceneHierarchy::new();
/// let a = h.push(vec![], vec![0, 1, 2]);
/// let b = h.push(vec![], vec![3, 4]);
/// h.push(vec![a, b], vec![]);
/// assert_eq!(h.nodes.len(), 3);
/// ```
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SceneHierarchy {
    /// The groups.
    pub nodes: Vec<SceneNode>,
}

/// One group of a [`SceneHierarchy`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SceneNode {
    /// Its child groups, by index into [`SceneHierarchy::nodes`].
    pub children: Vec<u32>,
    /// The shapes it holds itself, by index into [`Scene::shapes`](super::Scene::shapes).
    pub prims: Vec<u32>,
}

impl SceneHierarchy {
    /// No groups.
    pub const fn new() -> Self {
        Self { nodes: Vec::new() }
    }

    /// Adds a group; returns its index.
    pub fn push(&mut self, children: Vec<u32>, prims: Vec<u32>) -> u32 {
        self.nodes.push(SceneNode { children, prims });
        (self.nodes.len() - 1) as u32
    }
}
