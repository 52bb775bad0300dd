//! pipetrack capture stage (to be written).
