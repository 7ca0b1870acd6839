/*
 * The PD-type controller of the paper (section 4) as a user's own C program on the rig:
 *   a_des = qdd_nominal - 2 lambda (qd - qd_nominal) - lambda^2 (q - q_nominal)
 *   Q     = H^(q) a_des + C^(q, qd) qd + g^(q)        (the scenario's rough model)
 * in the same floating-point operations, in the same order, as the built-in `pd`, so that a
 * lockstep recording is bit-identical to the built-in controller's. Build and run:
 *
 *   cargo build --release -p hilrig-ffi
 *   cc -O2 -ffp-contract=off -o pd examples/c/pd.c -Iffi/include -Ltarget/release -lhilrig \
 *      -Wl,-rpath,$PWD/target/release
 *   ./pd --config FILE --namespace NS
 *
 * (-ffp-contract=off: no fused multiply-add, which would round differently from the rig's.)
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hilrig.h"

static int usage(const char *program) {
    fprintf(stderr, "usage: %s --config FILE [--namespace NS]\n", program);
    return 2;
}

static int failed(const char *what, HilrigStatus status) {
    fprintf(stderr, "pd: %s: %s: %s\n", what, hilrig_status_name(status), hilrig_last_error());
    return status == HILRIG_STATUS_INVALID_ARGUMENT ? 2 : 1;
}

int main(int argc, char **argv) {
    HilrigOptions options = hilrig_options_default();
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--config") == 0 && i + 1 < argc) {
            options.config = argv[++i];
        } else if (strcmp(argv[i], "--namespace") == 0 && i + 1 < argc) {
            options.rig_namespace = argv[++i];
        } else {
            return usage(argv[0]);
        }
    }
    if (options.config == NULL) {
        return usage(argv[0]);
    }
    options.handle_signals = 1; /* Ctrl-C stops the run cleanly */

    HilrigSession *session = NULL;
    HilrigStatus status = hilrig_open(&options, &session);
    if (status != HILRIG_STATUS_OK) {
        return failed("open", status);
    }
    HilrigState state;
    HilrigReference ref;
    unsigned long long answered = 0;
    for (;;) {
        status = hilrig_wait(session, -1.0, &state);
        if (status == HILRIG_STATUS_TIMEOUT) {
            continue;
        }
        if (status != HILRIG_STATUS_OK) {
            break;
        }
        status = hilrig_reference(session, &state, &ref);
        if (status != HILRIG_STATUS_OK) {
            break;
        }
        double lambda = ref.lambda;
        double a_des[2], force[2];
        for (int i = 0; i < 2; i++) {
            double e = state.q_measured[i] - ref.q_nominal[i];
            double e_rate = state.qd_measured[i] - ref.qd_nominal[i];
            a_des[i] = ref.qdd_nominal[i] - 2.0 * lambda * e_rate - lambda * lambda * e;
        }
        status = hilrig_inverse_dynamics(session, state.q_measured, state.qd_measured, a_des, force);
        if (status != HILRIG_STATUS_OK) {
            break;
        }
        status = hilrig_send(session, force, NULL, 0);
        if (status != HILRIG_STATUS_OK) {
            break;
        }
        answered++;
    }
    if (status != HILRIG_STATUS_STOP) {
        int code = failed("run", status);
        hilrig_close(session);
        return code;
    }
    status = hilrig_close(session);
    if (status != HILRIG_STATUS_OK) {
        return failed("close", status);
    }
    fprintf(stderr, "pd: answered %llu states\n", answered);
    return 0;
}
