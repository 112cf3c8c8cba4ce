// The problem and the terrain, bound at group 0, bindings 0 and 1, by every kernel.

@group(0) @binding(0) var<uniform> problem: Problem;
// The problem, copied from the uniform buffer once at the top of each entry point. llvmpipe
// reads a uniform with one scalar load only outside all control flow; inside a loop or
// branch every read becomes a bounds-checked 8-lane gather (the step loop had ~140 of them).
var<private> P: Problem;
// The row cubics of the terrain (`Terrain::row_cubics_f32`), one per texel.
@group(0) @binding(1) var terrain_tex: texture_storage_2d<rgba32float, read>;

// One candidate's flight and its result, in private memory: the stages of the event step
// (shared/locate.wgsl … shared/apply.wgsl) read and write them.
var<private> F: Flight;
var<private> R: CandResult;
