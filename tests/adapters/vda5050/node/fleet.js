#!/usr/bin/env node
/*
 * A fleet of vda-5050-lib AGVs (AgvController + VirtualAgvAdapter) and its master control
 * (MasterController giving each AGV one order), for fleetlight's tests: third-party code
 * on both sides of fleetlight. Driven by one JSON argument, prints JSON lines:
 *
 *   {"ev":"ready"}                                  every AGV online, orders not yet given
 *   {"ev":"order","agv":s}                          its order was assigned
 *   {"ev":"pos","t":ms,"agv":s,"x":..,"y":..,"paused":b,"driving":b}   every sampleMs
 *   {"ev":"action","agv":s,"type":..,"id":..,"status":..}  an instant action's new status
 *   {"ev":"errors","agv":s,"errors":[...]}          the AGV's state.errors when they change
 *   {"ev":"done","agv":s,"withError":b,"byCancelation":b,"lastNodeId":..}  order processed
 *   {"ev":"end","reason":"done"|"timeout"}
 *
 * Argument: {"broker": "mqtt://127.0.0.1:1883", "interfaceName": "uagv",
 *   "vdaVersion": "2.0.0", "manufacturer": "lib", "tickRate": 20,
 *   "publishStateInterval": ms, "publishVisualizationInterval": ms,
 *   "sampleMs": 50, "startAfterMs": 1000, "timeoutMs": 30000, "master": true, "mapId": "local",
 *   "orders": true (false: the AGVs only stand; publishVisualizationInterval 0: none),
 *   "agvs": [{"serial": "a1", "route": [[x, y], ...], "speed": 1.5,
 *             "refusePause": false}]}
 * An AGV with "refusePause" rejects every startPause as not executable (a safety veto):
 * the library then reports the action in its state's errors, as it does for any refused
 * instant action. The script ends by itself: when every order is processed, or at
 * timeoutMs.
 */
"use strict";

const { AgvController, MasterController, VirtualAgvAdapter, BlockingType } = require("vda-5050-lib");

const cfg = JSON.parse(process.argv[2]);
const out = obj => process.stdout.write(JSON.stringify(obj) + "\n");
const t0 = Date.now();

class RefusingAgvAdapter extends VirtualAgvAdapter {
    isActionExecutable(context) {
        if (context.action.actionType === "startPause") {
            return [{ referenceKey: AgvController.REF_KEY_ERROR_DESCRIPTION_DETAIL, referenceValue: "pause vetoed by the safety controller" }];
        }
        return super.isActionExecutable(context);
    }
}

function clientOptions() {
    return {
        interfaceName: cfg.interfaceName || "uagv",
        transport: { brokerUrl: cfg.broker, heartbeat: 2, reconnectPeriod: 500 },
        vdaVersion: cfg.vdaVersion || "2.0.0",
    };
}

function heading(a, b) {
    return Math.atan2(b[1] - a[1], b[0] - a[0]);
}

function orderFor(agv, manufacturer) {
    const route = agv.route;
    const nodes = route.map((p, i) => ({
        nodeId: `${agv.serial}-n${i}`,
        sequenceId: 2 * i,
        released: true,
        nodePosition: {
            x: p[0], y: p[1], mapId: cfg.mapId || "local",
            theta: heading(route[Math.max(0, i - 1)], route[Math.max(1, i)]),
        },
        actions: [],
    }));
    const edges = route.slice(1).map((p, i) => ({
        edgeId: `${agv.serial}-e${i}`,
        sequenceId: 2 * i + 1,
        released: true,
        startNodeId: nodes[i].nodeId,
        endNodeId: nodes[i + 1].nodeId,
        actions: [],
    }));
    return { orderId: `order-${agv.serial}`, orderUpdateId: 0, nodes, edges };
}

async function main() {
    const manufacturer = cfg.manufacturer || "lib";
    const agvs = cfg.agvs.map(a => {
        const start = a.route[0];
        const theta = heading(a.route[0], a.route[1]);
        const controller = new AgvController(
            { manufacturer, serialNumber: a.serial },
            clientOptions(),
            {
                agvAdapterType: a.refusePause ? RefusingAgvAdapter : VirtualAgvAdapter,
                publishStateInterval: cfg.publishStateInterval ?? 30000,
                publishVisualizationInterval: cfg.publishVisualizationInterval ?? 1000,
            },
            {
                initialPosition: { mapId: cfg.mapId || "local", x: start[0], y: start[1], theta, lastNodeId: "" },
                vehicleSpeed: a.speed || 1.5,
                tickRate: cfg.tickRate || 20,
            },
        );
        return { cfg: a, controller, done: false, errors: "[]" };
    });
    await Promise.all(agvs.map(a => a.controller.start()));

    let master;
    const finished = new Promise(resolve => {
        const check = () => agvs.every(a => a.done) && resolve("done");
        agvs.check = check;
    });
    if (cfg.master !== false) {
        master = new MasterController(clientOptions(), {});
        await master.start();
    }
    // what each AGV says about itself, through the library's own state handling
    const seen = new Map();
    if (master) {
        await master.subscribe("state", { manufacturer }, (state, agvId) => {
            const a = agvs.find(x => x.cfg.serial === agvId.serialNumber);
            if (!a) return;
            const errors = JSON.stringify(state.errors || []);
            if (errors !== a.errors) {
                a.errors = errors;
                out({ ev: "errors", agv: a.cfg.serial, errors: state.errors || [] });
            }
            for (const s of state.actionStates || []) {
                const key = `${agvId.serialNumber}/${s.actionId}`;
                if (seen.get(key) !== s.actionStatus) {
                    seen.set(key, s.actionStatus);
                    out({ ev: "action", agv: a.cfg.serial, type: s.actionType, id: s.actionId, status: s.actionStatus });
                }
            }
        });
    }
    out({ ev: "ready" });

    const sampler = setInterval(() => {
        const t = Date.now() - t0;
        for (const a of agvs) {
            const v = a.controller._agvAdapter.vehicleState;
            if (!v) continue;
            out({ ev: "pos", t, agv: a.cfg.serial, x: v.position.x, y: v.position.y, paused: v.isPaused, driving: v.isDriving });
        }
    }, cfg.sampleMs || 50);

    await new Promise(r => setTimeout(r, cfg.startAfterMs || 1000));
    if (master && cfg.orders !== false) {
        await Promise.all(agvs.map(async a => {
            await master.assignOrder({ manufacturer, serialNumber: a.cfg.serial }, orderFor(a.cfg, manufacturer), {
                onOrderProcessed: (withError, byCancelation, active, ctx) => {
                    a.done = true;
                    out({ ev: "done", agv: a.cfg.serial, withError: !!withError, byCancelation, lastNodeId: ctx.state.lastNodeId });
                    agvs.check();
                },
            });
            out({ ev: "order", agv: a.cfg.serial });
        }));
    }
    const timeout = new Promise(resolve => setTimeout(() => resolve("timeout"), cfg.timeoutMs || 30000));
    const reason = await Promise.race([finished, timeout]);
    clearInterval(sampler);
    // a last look: the errors of every AGV as they stand now
    for (const a of agvs) {
        out({ ev: "final", agv: a.cfg.serial, errors: a.controller._currentState.errors || [], paused: a.controller._agvAdapter.vehicleState.isPaused });
    }
    out({ ev: "end", reason });
    await Promise.race([
        Promise.all([...agvs.map(a => a.controller.stop()), master ? master.stop() : null]),
        new Promise(r => setTimeout(r, 2000)),
    ]);
    process.exit(0);
}

main().catch(err => {
    out({ ev: "fatal", error: String(err && err.stack || err) });
    process.exit(2);
});
