//! pipetrack motion stage (to be written).
