// The problem and the terrain, bound at group 0, bindings 0 and 1, by every kernel.

@group(0) @binding(0) var<uniform> problem: Problem;
// The problem, copied from the uniform buffer once at the top of each entry point. llvmpipe
// reads a uniform with one scalar load only outside all control flow; inside a loop or
// branch every read becomes a bounds-checked 8-lane gather (the step loop had ~140 of them).
var<private> P: Problem;
// The terrain's row cubics, bound at binding 1 and read by `terrain_row` (the generated
// module shared/terrain_rows: a texture in f32, a storage buffer in f64).
#import shared/terrain_rows

// One candidate's flight and its result, in private memory: the stages of the event step
// (shared/locate.wgsl … shared/apply.wgsl) read and write them.
var<private> F: Flight;
var<private> R: CandResult;
