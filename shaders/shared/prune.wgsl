// The early stop of hopeless candidates (mirrors src/kernel/prune.rs): the selected cost so
// far plus rate_i × range_i (squared: no square root) of any vehicle still flying above the batch's threshold. Off
// when P.prune is 0.

fn hopeless(y: St, alive: u32) -> bool {
    if (P.prune == 0u) {
        return false;
    }
    let room = P.prune_above - (y.c.x + P.prune_c2 * y.c.y);
    if (room < 0.0) {
        return true;
    }
    let room2 = room * room;
    var over = false;
    #for i in 0..NV
    {
        let d = pos(y, i) - P.veh[i].xy;
        over = over || (is_active(alive, i) && P.prune_rate2[i / 4u][i % 4u] * dot(d, d) > room2);
    }
    #endfor
    return over;
}
