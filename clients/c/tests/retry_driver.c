/*
 * The C client's side of the shared retry-protocol test
 * (tests/common/retry.rs): reads one command per line on stdin and answers
 * each with one JSON line on stdout.
 *
 *   create PATH          builds a domain from the scene file PATH
 *   step DT TIMEOUT      one plain step of DT [s], deadline TIMEOUT [s] (0: none)
 *   time                 the domain's simulated time [s]
 *
 * The client connects to CALOR_ADDRESS with calor_client_set_retries(
 * CALOR_RETRIES, CALOR_RETRY_WAIT).
 */
#define _POSIX_C_SOURCE 200809L
#include <calor.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static char *slurp(const char *path) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  char *text = malloc((size_t)n + 1);
  size_t got = fread(text, 1, (size_t)n, f);
  text[got] = '\0';
  fclose(f);
  return text;
}

int main(void) {
  const char *addr = getenv("CALOR_ADDRESS");
  calor_client *client = NULL;
  if (!addr || calor_connect(addr, NULL, NULL, 0.0, &client) != CALOR_OK) {
    printf("{\"error\": \"connect: %s\"}\n", client ? calor_client_error_message(client) : "no CALOR_ADDRESS");
    return 1;
  }
  if (calor_client_set_retries(client, atoi(getenv("CALOR_RETRIES")), atof(getenv("CALOR_RETRY_WAIT"))) != CALOR_OK) {
    printf("{\"error\": \"retries: %s\"}\n", calor_client_error_message(client));
    return 1;
  }
  calor_domain *domain = NULL;
  char line[4096];
  while (fgets(line, sizeof line, stdin)) {
    char cmd[16] = "", path[4000] = "";
    double dt = 0.0, timeout = 0.0;
    if (sscanf(line, "%15s", cmd) != 1) continue;
    if (strcmp(cmd, "create") == 0 && sscanf(line, "%*s %3999s", path) == 1) {
      char *scene = slurp(path);
      calor_domain_info info;
      if (scene && calor_domain_create(client, scene, CALOR_BACKEND_DEFAULT, CALOR_PRECISION_DEFAULT, &domain) == CALOR_OK &&
          calor_domain_get_info(domain, &info) == CALOR_OK) {
        printf("{\"domain\": \"%s\", \"time_step\": %.17g}\n", calor_domain_id(domain), info.time_step);
      } else {
        printf("{\"error\": \"create: %s\"}\n", scene ? calor_client_error_message(client) : "no scene file");
      }
      free(scene);
    } else if (strcmp(cmd, "step") == 0 && sscanf(line, "%*s %lf %lf", &dt, &timeout) == 2) {
      calor_step_options o = {0, NULL, 0, 0.0, timeout};
      calor_step_result r;
      double start = now();
      int s = calor_step(domain, dt, NULL, 0, &o, &r);
      double elapsed = now() - start;
      if (s == CALOR_OK) {
        printf("{\"ok\": true, \"attempts\": %d, \"committed_time\": %.17g, \"replayed\": %s, \"elapsed\": %.6f}\n",
               r.attempts, r.committed_time, r.replayed ? "true" : "false", elapsed);
      } else {
        printf("{\"ok\": false, \"code\": \"%s\", \"attempts\": %d, \"field\": \"%s\", \"elapsed\": %.6f}\n",
               calor_status_name(s), r.attempts, calor_domain_error_field(domain), elapsed);
      }
    } else if (strcmp(cmd, "time") == 0) {
      calor_domain_info info;
      if (calor_domain_get_info(domain, &info) == CALOR_OK) {
        printf("{\"time\": %.17g}\n", info.time);
      } else {
        printf("{\"error\": \"time: %s\"}\n", calor_domain_error_message(domain));
      }
    } else {
      printf("{\"error\": \"unknown command\"}\n");
    }
    fflush(stdout);
  }
  calor_domain_free(domain);
  calor_client_free(client);
  return 0;
}
