//! The workspace's arrays and scalars and the solver's parameters, declared
//! while tracing: the order of the declarations names them in the emitted
//! code and fixes the workspace layout.

use super::Tracer;
use crate::describe::ir::*;

impl Tracer {
    /// A workspace array that every function writes before it reads (see `scratch`).
    pub fn scratch_array(&mut self, name: &str, doc: &str, stages: usize, width: usize) -> ArrayId {
        let id = self.array(name, doc, stages, width);
        self.scratch.insert(id);
        id
    }

    pub fn array(&mut self, name: &str, doc: &str, stages: usize, width: usize) -> ArrayId {
        self.arrays.push(Array {
            name: name.into(),
            doc: doc.into(),
            stages,
            width,
        });
        ArrayId(self.arrays.len() - 1)
    }

    pub fn scalar(&mut self, name: &str, doc: &str) -> ScalarId {
        self.scalars.push(Scalar {
            name: name.into(),
            doc: doc.into(),
        });
        ScalarId(self.scalars.len() - 1)
    }

    pub fn param(&mut self, kind: ParamKind, name: &str, doc: &str, shape: ParamShape) -> ParamId {
        self.params.push(Param {
            name: name.into(),
            doc: doc.into(),
            shape,
            kind,
        });
        ParamId(self.params.len() - 1)
    }
}
