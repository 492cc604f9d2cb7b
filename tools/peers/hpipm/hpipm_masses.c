/*
 * hpipm_masses.c: time HPIPM's OCP QP IPM on one MPC problem read from a data
 * file written by mkdata.py (oscillating masses, or the AR.Drone axis).
 *
 *   hpipm_masses DATA MODE [SECONDS] [--x0 elim|box] [--dump FILE]
 *
 * MODE: SPEED_ABS, SPEED, BALANCE or ROBUST (d_ocp_qp_ipm_arg_set_default).
 * Prints one JSON line on stdout; residual diagnostics as one JSON line on stderr.
 *
 * The problem (horizon N, x(k+1) = A x(k) + B u(k), k = 0..N-1):
 *   min  sum_{k=0}^{N-1} u'Ru + sum_{k=1}^{N} x'Qx + g'x  (+ 1/2 Z s^2 + z s, soft rows)
 *   s.t. x(0) = x0, state boxes on x(1..N), input boxes on u(0..N-1),
 *        terminal equalities x_i(N) = value.
 * The data file holds HPIPM's scaling (H = 2Q, ...), so the objective
 * 1/2 z'Hz + g'z computed here is fastmpc's x'Qx + u'Ru + ... (constant dropped).
 *
 * x0 handling: "elim" (default) makes stage 0 input-only (nx[0] = 0) with
 * b0 = A x0; "box" keeps x(0) as a variable fixed by lbx = ubx = x0
 * (nbx[0] = nx), the way HPIPM's getting-started example states it.
 *
 * Timing: only d_ocp_qp_ipm_solve, CLOCK_MONOTONIC around each call. Every
 * call is a cold start: warm_start = 0 (the mode defaults), so the solver
 * re-initialises the iterate and resets its workspace flags on entry.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <blasfeo_d_aux_ext_dep.h>
#include <hpipm_d_ocp_qp_dim.h>
#include <hpipm_d_ocp_qp.h>
#include <hpipm_d_ocp_qp_sol.h>
#include <hpipm_d_ocp_qp_ipm.h>
#include <hpipm_d_ocp_qp_res.h>

struct box {
	int idx;
	double lo, up;
	int soft;
	double Z, z; /* HPIPM scaling: Z = 2 rho2, z = rho1 */
};

struct problem {
	char name[128];
	int N, nx, nu;
	double *A, *B, *x0;  /* column-major */
	double *Qd, *qv, *Qfd, *qfv, *Rd, *rv;
	int nxb, nub, nterm;
	struct box *xb, *ub;
	int *tidx;
	double *tval;
};

static void die(const char *msg)
	{
	fprintf(stderr, "hpipm_masses: %s\n", msg);
	exit(2);
	}

static double *read_vec(FILE *f, int n)
	{
	double *v = malloc((n > 0 ? n : 1) * sizeof(double));
	for (int i = 0; i < n; i++)
		if (fscanf(f, "%lf", &v[i]) != 1) die("short data file");
	return v;
	}

static int cmp_box(const void *a, const void *b)
	{
	return ((const struct box *)a)->idx - ((const struct box *)b)->idx;
	}

static struct box *read_boxes(FILE *f, int *n)
	{
	if (fscanf(f, "%d", n) != 1) die("bad box count");
	struct box *b = malloc((*n > 0 ? *n : 1) * sizeof(struct box));
	for (int i = 0; i < *n; i++)
		if (fscanf(f, "%d %lf %lf %d %lf %lf", &b[i].idx, &b[i].lo, &b[i].up, &b[i].soft, &b[i].Z, &b[i].z) != 6)
			die("bad box line");
	qsort(b, *n, sizeof(struct box), cmp_box); /* ascending index within a stage */
	return b;
	}

static void read_problem(const char *path, struct problem *p)
	{
	FILE *f = fopen(path, "r");
	if (!f) die("cannot open data file");
	if (fscanf(f, "%127s %d %d %d", p->name, &p->N, &p->nx, &p->nu) != 4) die("bad header");
	int nx = p->nx, nu = p->nu;
	p->A = read_vec(f, nx * nx);
	p->B = read_vec(f, nx * nu);
	p->x0 = read_vec(f, nx);
	p->Qd = read_vec(f, nx);
	p->qv = read_vec(f, nx);
	p->Qfd = read_vec(f, nx);
	p->qfv = read_vec(f, nx);
	p->Rd = read_vec(f, nu);
	p->rv = read_vec(f, nu);
	p->xb = read_boxes(f, &p->nxb);
	p->ub = read_boxes(f, &p->nub);
	if (fscanf(f, "%d", &p->nterm) != 1) die("bad terminal count");
	p->tidx = malloc((p->nterm > 0 ? p->nterm : 1) * sizeof(int));
	p->tval = malloc((p->nterm > 0 ? p->nterm : 1) * sizeof(double));
	for (int i = 0; i < p->nterm; i++)
		if (fscanf(f, "%d %lf", &p->tidx[i], &p->tval[i]) != 2) die("bad terminal line");
	fclose(f);
	}

static double now_s(void)
	{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + 1e-9 * ts.tv_nsec;
	}

static int cmp_double(const void *a, const void *b)
	{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
	}

static int count_soft(const struct box *b, int n)
	{
	int s = 0;
	for (int i = 0; i < n; i++) s += b[i].soft;
	return s;
	}

int main(int argc, char **argv)
	{
	if (argc < 3) die("usage: hpipm_masses DATA MODE [SECONDS] [--x0 elim|box] [--dump FILE]");
	const char *data = argv[1], *mode_s = argv[2];
	double seconds = 1.5;
	int x0box = 0;
	const char *dump = NULL;
	for (int i = 3; i < argc; i++)
		{
		if (!strcmp(argv[i], "--x0") && i + 1 < argc) { x0box = !strcmp(argv[++i], "box"); }
		else if (!strcmp(argv[i], "--dump") && i + 1 < argc) { dump = argv[++i]; }
		else seconds = atof(argv[i]);
		}
	enum hpipm_mode mode;
	if (!strcmp(mode_s, "SPEED_ABS")) mode = SPEED_ABS;
	else if (!strcmp(mode_s, "SPEED")) mode = SPEED;
	else if (!strcmp(mode_s, "BALANCE")) mode = BALANCE;
	else if (!strcmp(mode_s, "ROBUST")) mode = ROBUST;
	else die("MODE must be SPEED_ABS, SPEED, BALANCE or ROBUST");

	struct problem p;
	read_problem(data, &p);
	int N = p.N, nx = p.nx, nu = p.nu;

	/* ---- dimensions ---- */
	int *vnx = calloc(N + 1, sizeof(int)), *vnu = calloc(N + 1, sizeof(int));
	int *vnbx = calloc(N + 1, sizeof(int)), *vnbu = calloc(N + 1, sizeof(int));
	int *vng = calloc(N + 1, sizeof(int)), *vns = calloc(N + 1, sizeof(int));
	int sx = count_soft(p.xb, p.nxb), su = count_soft(p.ub, p.nub);
	for (int k = 0; k <= N; k++)
		{
		vnx[k] = (k == 0 && !x0box) ? 0 : nx;
		vnu[k] = k < N ? nu : 0;
		vnbu[k] = k < N ? p.nub : 0;
		vnbx[k] = k == 0 ? (x0box ? nx : 0) : p.nxb;
		vng[k] = k == N ? p.nterm : 0;
		vns[k] = (k < N ? su : 0) + (k > 0 ? sx : 0);
		}

	struct d_ocp_qp_dim dim;
	void *dim_mem = malloc(d_ocp_qp_dim_memsize(N));
	d_ocp_qp_dim_create(N, &dim, dim_mem);
	d_ocp_qp_dim_set_all(vnx, vnu, vnbx, vnbu, vng, vns, &dim);

	/* ---- QP data ---- */
	struct d_ocp_qp qp;
	void *qp_mem = malloc(d_ocp_qp_memsize(&dim));
	d_ocp_qp_create(&dim, &qp, qp_mem);

	int big = nx + nu + p.nxb + p.nub + p.nterm + 8;
	double *mat = calloc((size_t)big * big, sizeof(double));
	double *v1 = calloc(big, sizeof(double)), *v2 = calloc(big, sizeof(double));
	double *v3 = calloc(big, sizeof(double)), *v4 = calloc(big, sizeof(double));
	int *iv = calloc(big, sizeof(int));

	for (int k = 0; k <= N; k++)
		{
		/* dynamics */
		if (k < N)
			{
			d_ocp_qp_set_B(k, p.B, &qp);
			if (k == 0 && !x0box)
				{
				/* b0 = A x0 */
				for (int i = 0; i < nx; i++)
					{
					v1[i] = 0.0;
					for (int j = 0; j < nx; j++) v1[i] += p.A[i + j * nx] * p.x0[j];
					}
				d_ocp_qp_set_b(k, v1, &qp);
				}
			else
				{
				d_ocp_qp_set_A(k, p.A, &qp);
				memset(v1, 0, nx * sizeof(double));
				d_ocp_qp_set_b(k, v1, &qp);
				}
			/* R, r */
			memset(mat, 0, (size_t)nu * nu * sizeof(double));
			for (int i = 0; i < nu; i++) mat[i + i * nu] = p.Rd[i];
			d_ocp_qp_set_R(k, mat, &qp);
			d_ocp_qp_set_r(k, p.rv, &qp);
			}
		/* Q, q (zero at stage 0 in the box variant: x(0) is fixed, a constant) */
		if (vnx[k] > 0)
			{
			memset(mat, 0, (size_t)nx * nx * sizeof(double));
			const double *Qd = k == N ? p.Qfd : p.Qd, *qv = k == N ? p.qfv : p.qv;
			for (int i = 0; i < nx; i++) mat[i + i * nx] = k == 0 ? 0.0 : Qd[i];
			d_ocp_qp_set_Q(k, mat, &qp);
			for (int i = 0; i < nx; i++) v1[i] = k == 0 ? 0.0 : qv[i];
			d_ocp_qp_set_q(k, v1, &qp);
			}
		/* input boxes */
		if (vnbu[k] > 0)
			{
			for (int i = 0; i < p.nub; i++) { iv[i] = p.ub[i].idx; v1[i] = p.ub[i].lo; v2[i] = p.ub[i].up; }
			d_ocp_qp_set_idxbu(k, iv, &qp);
			d_ocp_qp_set_lbu(k, v1, &qp);
			d_ocp_qp_set_ubu(k, v2, &qp);
			}
		/* state boxes */
		if (vnbx[k] > 0)
			{
			if (k == 0)
				for (int i = 0; i < nx; i++) { iv[i] = i; v1[i] = p.x0[i]; v2[i] = p.x0[i]; }
			else
				for (int i = 0; i < p.nxb; i++) { iv[i] = p.xb[i].idx; v1[i] = p.xb[i].lo; v2[i] = p.xb[i].up; }
			d_ocp_qp_set_idxbx(k, iv, &qp);
			d_ocp_qp_set_lbx(k, v1, &qp);
			d_ocp_qp_set_ubx(k, v2, &qp);
			}
		/* terminal equalities as general rows C x(N) with lg = ug */
		if (vng[k] > 0)
			{
			int ng = vng[k];
			memset(mat, 0, (size_t)ng * nx * sizeof(double));
			for (int i = 0; i < ng; i++) { mat[i + p.tidx[i] * ng] = 1.0; v1[i] = p.tval[i]; }
			d_ocp_qp_set_C(k, mat, &qp);
			d_ocp_qp_set_lg(k, v1, &qp);
			d_ocp_qp_set_ug(k, v1, &qp);
			}
		/* soft rows: idxs_rev over [u boxes, x boxes, general rows] */
		if (vns[k] > 0)
			{
			int nb = vnbu[k] + vnbx[k] + vng[k], s = 0;
			for (int i = 0; i < nb; i++) iv[i] = -1;
			if (vnbu[k] > 0)
				for (int i = 0; i < p.nub; i++)
					if (p.ub[i].soft) { iv[i] = s; v1[s] = p.ub[i].Z; v2[s] = p.ub[i].z; s++; }
			if (k > 0)
				for (int i = 0; i < p.nxb; i++)
					if (p.xb[i].soft) { iv[vnbu[k] + i] = s; v1[s] = p.xb[i].Z; v2[s] = p.xb[i].z; s++; }
			d_ocp_qp_set_idxs_rev(k, iv, &qp);
			d_ocp_qp_set_Zl(k, v1, &qp);
			d_ocp_qp_set_Zu(k, v1, &qp);
			d_ocp_qp_set_zl(k, v2, &qp);
			d_ocp_qp_set_zu(k, v2, &qp);
			memset(v3, 0, s * sizeof(double));
			d_ocp_qp_set_lls(k, v3, &qp);
			d_ocp_qp_set_lus(k, v3, &qp);
			}
		}

	/* ---- solution, arg, workspace (setup, outside the timed region) ---- */
	struct d_ocp_qp_sol sol;
	void *sol_mem = malloc(d_ocp_qp_sol_memsize(&dim));
	d_ocp_qp_sol_create(&dim, &sol, sol_mem);

	struct d_ocp_qp_ipm_arg arg;
	void *arg_mem = malloc(d_ocp_qp_ipm_arg_memsize(&dim));
	d_ocp_qp_ipm_arg_create(&dim, &arg, arg_mem);
	d_ocp_qp_ipm_arg_set_default(mode, &arg);
	int ws0 = 0;
	d_ocp_qp_ipm_arg_set_warm_start(&ws0, &arg); /* already the default; made explicit */

	struct d_ocp_qp_ipm_ws ws;
	void *ws_mem = malloc(d_ocp_qp_ipm_ws_memsize(&dim, &arg));
	d_ocp_qp_ipm_ws_create(&dim, &arg, &ws, ws_mem);

	/* ---- timing ---- */
	int status = -1, iters = -1;
	for (int i = 0; i < 20; i++) d_ocp_qp_ipm_solve(&qp, &sol, &arg, &ws); /* warm-up of caches, not of the iterate */
	size_t cap = 1 << 16, n = 0;
	double *t = malloc(cap * sizeof(double));
	int bad = 0;
	double start = now_s();
	while (now_s() - start < seconds || n < 11)
		{
		double t0 = now_s();
		d_ocp_qp_ipm_solve(&qp, &sol, &arg, &ws);
		double t1 = now_s();
		d_ocp_qp_ipm_get_status(&ws, &status);
		d_ocp_qp_ipm_get_iter(&ws, &iters);
		if (status != 0) bad++;
		if (n == cap) { cap *= 2; t = realloc(t, cap * sizeof(double)); }
		t[n++] = t1 - t0;
		}
	qsort(t, n, sizeof(double), cmp_double);
	double tmin = t[0], tmed = n % 2 ? t[n / 2] : 0.5 * (t[n / 2 - 1] + t[n / 2]);

	/* ---- objective in fastmpc's convention, from the last solution ---- */
	double cost = 0.0;
	for (int k = 0; k <= N; k++)
		{
		if (k < N)
			{
			d_ocp_qp_sol_get_u(k, &sol, v1);
			for (int i = 0; i < nu; i++) cost += 0.5 * p.Rd[i] * v1[i] * v1[i] + p.rv[i] * v1[i];
			}
		if (k > 0)
			{
			const double *Qd = k == N ? p.Qfd : p.Qd, *qv = k == N ? p.qfv : p.qv;
			d_ocp_qp_sol_get_x(k, &sol, v1);
			for (int i = 0; i < nx; i++) cost += 0.5 * Qd[i] * v1[i] * v1[i] + qv[i] * v1[i];
			}
		if (vns[k] > 0)
			{
			int s = 0;
			d_ocp_qp_sol_get_sl(k, &sol, v3);
			d_ocp_qp_sol_get_su(k, &sol, v4);
			if (vnbu[k] > 0)
				for (int i = 0; i < p.nub; i++)
					if (p.ub[i].soft) { v1[s] = p.ub[i].Z; v2[s] = p.ub[i].z; s++; }
			if (k > 0)
				for (int i = 0; i < p.nxb; i++)
					if (p.xb[i].soft) { v1[s] = p.xb[i].Z; v2[s] = p.xb[i].z; s++; }
			for (int i = 0; i < s; i++)
				cost += 0.5 * v1[i] * (v3[i] * v3[i] + v4[i] * v4[i]) + v2[i] * (v3[i] + v4[i]);
			}
		}

	/* ---- residuals of the last solution (outside the timed region) ---- */
	struct d_ocp_qp_res res;
	void *res_mem = malloc(d_ocp_qp_res_memsize(&dim));
	d_ocp_qp_res_create(&dim, &res, res_mem);
	struct d_ocp_qp_res_ws res_ws;
	void *res_ws_mem = malloc(d_ocp_qp_res_ws_memsize(&dim));
	d_ocp_qp_res_ws_create(&dim, &res_ws, res_ws_mem);
	d_ocp_qp_res_compute(&qp, &sol, &res, &res_ws);
	d_ocp_qp_res_compute_inf_norm(&res);
	double rs, re, ri, rc;
	d_ocp_qp_res_get_max_res_stat(&res, &rs);
	d_ocp_qp_res_get_max_res_eq(&res, &re);
	d_ocp_qp_res_get_max_res_ineq(&res, &ri);
	d_ocp_qp_res_get_max_res_comp(&res, &rc);

	printf("{\"problem\":\"%s\",\"n\":%d,\"m\":%d,\"T\":%d,\"mode\":\"%s\",\"min_us\":%.3f,\"median_us\":%.3f,"
	       "\"iterations\":%d,\"status\":%d,\"cost\":%.10g}\n",
	       p.name, nx, nu, N, mode_s, 1e6 * tmin, 1e6 * tmed, iters, status, cost);
	fprintf(stderr, "{\"problem\":\"%s\",\"mode\":\"%s\",\"x0\":\"%s\",\"solves\":%zu,\"nonzero_status_solves\":%d,"
	        "\"res_stat\":%.3e,\"res_eq\":%.3e,\"res_ineq\":%.3e,\"res_comp\":%.3e,\"hpipm_obj\":%.10g}\n",
	        p.name, mode_s, x0box ? "box" : "elim", n, bad, rs, re, ri, rc, res.obj);

	/* ---- optional dump of the solution, for check.py ---- */
	if (dump)
		{
		FILE *f = fopen(dump, "w");
		if (!f) die("cannot write dump file");
		fprintf(f, "{\"N\":%d,\"u\":[", N);
		for (int k = 0; k < N; k++)
			{
			d_ocp_qp_sol_get_u(k, &sol, v1);
			fprintf(f, "%s[", k ? "," : "");
			for (int i = 0; i < nu; i++) fprintf(f, "%s%.17g", i ? "," : "", v1[i]);
			fprintf(f, "]");
			}
		fprintf(f, "],\"x\":[");
		for (int k = 1; k <= N; k++)
			{
			d_ocp_qp_sol_get_x(k, &sol, v1);
			fprintf(f, "%s[", k > 1 ? "," : "");
			for (int i = 0; i < nx; i++) fprintf(f, "%s%.17g", i ? "," : "", v1[i]);
			fprintf(f, "]");
			}
		/* slacks of the soft state boxes at stages 1..N, in index order: [idx, sl, su] */
		fprintf(f, "],\"soft_x\":[");
		for (int k = 1; k <= N; k++)
			{
			d_ocp_qp_sol_get_sl(k, &sol, v3);
			d_ocp_qp_sol_get_su(k, &sol, v4);
			int s = (k < N) ? su : 0;
			fprintf(f, "%s[", k > 1 ? "," : "");
			int first = 1;
			for (int i = 0; i < p.nxb; i++)
				if (p.xb[i].soft)
					{
					fprintf(f, "%s[%d,%.17g,%.17g]", first ? "" : ",", p.xb[i].idx, v3[s], v4[s]);
					first = 0;
					s++;
					}
			fprintf(f, "]");
			}
		fprintf(f, "],\"cost\":%.17g}\n", cost);
		fclose(f);
		}
	return status == 0 && bad == 0 ? 0 : 1;
	}
